//! Writes the seed corpora of the fuzz targets into `fuzz/corpus/<target>/`.
//!
//! Everything is made here: scene graphs and point clouds by the library itself, images by the
//! `image` crate, `.npy` files, model answers and dataset text files by hand. Nothing is copied
//! from a dataset. Run from `fuzz/` with `./seedgen.sh` (or `cargo run --release` in this folder
//! with `-- <corpus dir>`); it replaces the files it writes and leaves others alone.

use std::fs;
use std::io::Cursor;
use std::path::PathBuf;

use base64::Engine as _;
use image::{DynamicImage, GrayImage, ImageBuffer, ImageFormat, Luma, LumaA, Rgb, Rgba};
use serde_json::json;
use zing3d_geometry::PointCloud;
use zing3d_geometry::nalgebra::Point3;
use zing3d_graph::{
    CheckStatus, GraphConfig, ObjectNode, Observation, PlyColorMode, PlyEncoding, PlyOptions, RoomNode,
    SaveOptions, SceneGraph,
};

type Res<T> = Result<T, Box<dyn std::error::Error>>;

struct Corpus {
    root: PathBuf,
    written: usize,
    bytes: usize,
}

impl Corpus {
    fn put(&mut self, target: &str, name: &str, data: impl AsRef<[u8]>) -> Res<()> {
        let dir = self.root.join(target);
        fs::create_dir_all(&dir)?;
        let data = data.as_ref();
        fs::write(dir.join(name), data)?;
        self.written += 1;
        self.bytes += data.len();
        Ok(())
    }
}

fn main() -> Res<()> {
    let root = std::env::args().nth(1).map_or_else(|| PathBuf::from("corpus"), PathBuf::from);
    let mut c = Corpus { root, written: 0, bytes: 0 };
    vlm_answer(&mut c)?;
    prune_answer(&mut c)?;
    graph_json(&mut c)?;
    ply(&mut c)?;
    npy(&mut c)?;
    depth_image(&mut c)?;
    color_image(&mut c)?;
    trajectory(&mut c)?;
    checkpoint(&mut c)?;
    ros(&mut c)?;
    println!("wrote {} seed files ({} bytes) under {}", c.written, c.bytes, c.root.display());
    Ok(())
}

// ---------------------------------------------------------------------------------------------
// VLM answers

/// A clean chunk answer for 3 frames, Gemini convention (`[ymin, xmin, ymax, xmax]` on 0..1000).
const GOOD: &str = r#"{"frames":["00000","00001","00002"],"room_type":"kitchen","objects":[
 {"id":1,"label":"chair","description":"a wooden chair","category":"furniture","room_type":"kitchen",
  "boxes":[{"frame":0,"box_2d":[100,100,500,500]},{"frame":2,"box_2d":[100,200,500,600]}]},
 {"id":2,"label":"table","description":"a table","category":"furniture","room_type":"kitchen",
  "boxes":[{"frame":1,"box_2d":[400,0,900,1000]}]},
 {"id":3,"label":"mug","description":"a white mug on the table","category":"kitchenware","room_type":"",
  "boxes":[{"frame":1,"box_2d":[380,420,430,470]},{"frame":2,"box_2d":[-20,950,60,1010]}]}],
 "relations":[{"subject":1,"predicate":"next to","object":2},{"subject":3,"predicate":"on","object":2}]}"#;

fn mask_png_base64(w: u32, h: u32) -> Res<String> {
    let img = GrayImage::from_fn(w, h, |x, y| Luma([if (x + y) % 2 == 0 { 255 } else { 40 }]));
    let png = encode(&DynamicImage::ImageLuma8(img), ImageFormat::Png)?;
    Ok(base64::engine::general_purpose::STANDARD.encode(png))
}

fn vlm_answer(c: &mut Corpus) -> Res<()> {
    const T: &str = "vlm_answer";
    c.put(T, "good.json", GOOD)?;
    c.put(T, "fenced.txt", format!("Here is the scene graph:\n```json\n{GOOD}\n```\nDone."))?;
    c.put(T, "trailing_commas.json", GOOD.replace("}]}", "},],}").replace("]},", "],},"))?;
    c.put(T, "raw_newline.json", GOOD.replace("a wooden chair", "a wooden\nchair\twith \"arms\""))?;
    for percent in [15, 35, 55, 75, 95] {
        let mut cut = GOOD.len() * percent / 100;
        while !GOOD.is_char_boundary(cut) {
            cut -= 1;
        }
        c.put(T, &format!("truncated_{percent:02}.json"), &GOOD[..cut])?;
    }
    let mask = mask_png_base64(4, 4)?;
    c.put(
        T,
        "masks.json",
        json!({"room_type":"office","objects":[
            {"id":1,"label":"cup","boxes":[
                {"frame":0,"box_2d":[0,0,500,500],"mask":mask},
                {"frame":1,"box_2d":[10,10,200,300],"mask":format!("data:image/png;base64,{mask}")},
                {"frame":2,"box_2d":[0,0,500,500],"mask":"garbage"}]}]})
        .to_string(),
    )?;
    c.put(
        T,
        "string_ids.json",
        r#"{"room_type":"bedroom","objects":[{"id":"7","label":"bed","boxes":[{"frame":"0","box_2d":[0,0,999,999]}]},
{"id":" 8 ","label":"lamp","boxes":[{"frame":"1","box_2d":[1.5,2.25,300,400.75]}]}],
"relations":[{"subject":"7","predicate":"beside","object":"8"}]}"#,
    )?;
    c.put(
        T,
        "resolved.json",
        r#"{"room_type":"office","objects":[
{"id":1,"label":"desk","boxes":[{"frame":0,"box_2d":[0,0,500,500]}]},
{"id":1,"label":"monitor","boxes":[{"frame":0,"box_2d":[0,0,100,100]},{"frame":0,"box_2d":[0,0,200,200]}]},
{"id":3,"label":"white wall","boxes":[{"frame":0,"box_2d":[0,0,1000,1000]}]},
{"id":4,"label":"wall clock","boxes":[{"frame":1,"box_2d":[0,0,100,100]},{"frame":7,"box_2d":[0,0,100,100]}]},
{"id":5,"label":"lamp","boxes":[{"frame":0,"box_2d":[600,600,500,700]}]},
{"id":4294967295,"label":"rug","boxes":[{"frame":2,"box_2d":[900,0,1000,1000]}]}],
"relations":[{"subject":1,"predicate":"under","object":2},{"subject":"4","predicate":"above","object":"1"},
{"subject":4,"predicate":"","object":1},{"subject":4,"predicate":"above","object":4}],"frames":["a","b"]}"#,
    )?;
    let absolute = r#"{"room_type":"living room","objects":[{"id":0,"label":"sofa","boxes":[
{"frame":0,"box_2d":[12,40,600,470]},{"frame":1,"box_2d":[0,0,644,476]},{"frame":2,"box_2d":[700,500,900,600]}]}],"relations":[]}"#;
    c.put(T, "convention_xyxy1000", [b"\x02".as_slice(), absolute.as_bytes()].concat())?;
    c.put(T, "convention_absolute", [b"\x03".as_slice(), absolute.as_bytes()].concat())?;
    c.put(T, "convention_qwen25", [b"\x04".as_slice(), absolute.as_bytes()].concat())?;
    c.put(T, "not_json.txt", "I cannot help with that.")?;
    c.put(T, "array.json", "[1, 2, {\"room_type\": null}]")?;
    c.put(T, "nested.json", r#"{"room_type":"k","objects":[[[{"id":1}]]],"relations":{"a":[[]]}}"#)?;
    Ok(())
}

fn prune_answer(c: &mut Corpus) -> Res<()> {
    const T: &str = "prune_answer";
    c.put(
        T,
        "good.txt",
        "```json\n{\"goal_object\":3,\"relevant\":[{\"id\":1,\"reason\":\"holds it\"},{\"id\":2,\"reason\":\"next to it\"},{\"id\":99,\"reason\":\"unknown\"},{\"id\":1,\"reason\":\"again\"},{\"id\":3,\"reason\":\"goal\"}]}\n```",
    )?;
    let many: Vec<String> = [0u64, 1, 2, 4, 5, 7, 12, 42, 1000]
        .iter()
        .map(|i| format!(r#"{{"id":{i},"reason":"r{i}"}}"#))
        .collect();
    c.put(T, "many.json", format!("{{\"goal_object\":3,\"relevant\":[{}]}}", many.join(",")))?;
    c.put(T, "goal_only.json", r#"{"goal_object":18446744073709551615}"#)?;
    c.put(T, "unknown_goal.json", r#"{"goal_object":41,"relevant":[]}"#)?;
    c.put(T, "truncated.json", r#"{"goal_object":42,"relevant":[{"id":7,"reason":"the shelf it st"#)?;
    c.put(T, "wrong_types.json", r#"{"goal_object":"3","relevant":{"id":-1}}"#)?;
    Ok(())
}

// ---------------------------------------------------------------------------------------------
// Scene graphs and point clouds

fn grid_cloud(min: [f32; 3], n: usize, rgb: [u8; 3]) -> PointCloud {
    let mut c = PointCloud::with_capacity(n * n * n, true);
    for i in 0..n {
        for j in 0..n {
            for k in 0..n {
                #[allow(clippy::cast_precision_loss)]
                let d = |t: usize| t as f32 * 0.05 + 0.01;
                c.points.push(Point3::new(min[0] + d(i), min[1] + d(j), min[2] + d(k)));
                c.colors.push(rgb);
            }
        }
    }
    c
}

/// Two rooms, four objects with small clouds, relations with consistent and contradicted
/// predicates, a room adjacency: the shape of the graph tests' fixture, smaller.
fn tiny_graph() -> Res<SceneGraph> {
    let mut g = SceneGraph::new(GraphConfig::default())?;
    g.building_mut().name = "test flat".into();
    let living = g.insert_room(RoomNode::new("living room"));
    let bedroom = g.insert_room(RoomNode::new("bedroom").with_instance(2));
    let up = g.config().world_up;
    let node = |label: &str, min: [f32; 3], n: usize, rgb: [u8; 3]| {
        ObjectNode::from_cloud(label, grid_cloud(min, n, rgb), up).ok_or("cloud not finite")
    };
    let sofa = g.insert_object(
        node("sofa", [0.0, 0.0, 0.0], 2, [200, 30, 30])?
            .with_category("furniture")
            .with_description("a red fabric sofa")
            .with_source(0, 1)
            .with_observation(Observation {
                chunk: 0,
                frame_index: 3,
                frame_name: "frame000003".into(),
                bbox_px: [10.0, 20.0, 110.0, 220.5],
                mask_pixels: 1500,
                num_points: 300,
            })
            .with_confidence(0.9),
    );
    let table = g.insert_object(
        node("table", [1.0, 0.0, 0.0], 2, [120, 80, 40])?.with_category("furniture").with_source(0, 2),
    );
    let cup = g.insert_object(node("cup", [1.05, 0.05, 0.26], 1, [250, 250, 250])?.with_source(1, 0));
    let lamp = g.insert_object(
        node("lamp \"A&B\" <tall>", [5.0, 5.0, 0.0], 2, [10, 10, 200])?
            .with_description("it's <b>bright</b> & \"tall\"")
            .with_source(1, 4),
    );
    for (o, r) in [(sofa, living), (table, living), (cup, living), (lamp, bedroom)] {
        g.set_object_room(o, Some(r))?;
    }
    g.add_relation(cup, "on", table, 3)?;
    g.set_predicate_status(cup, table, "on", CheckStatus::Consistent)?;
    g.add_relation(cup, "inside", table, 1)?;
    g.set_predicate_status(cup, table, "inside", CheckStatus::Contradicted)?;
    g.add_relation(sofa, "next to", table, 2)?;
    g.add_relation(lamp, "on", cup, 1)?;
    g.set_predicate_status(lamp, cup, "on", CheckStatus::Contradicted)?;
    g.refresh_relation_distances(table)?;
    g.add_room_adjacency(living, bedroom)?;
    g.add_room_adjacency(bedroom, living)?;
    Ok(g)
}

fn graph_json(c: &mut Corpus) -> Res<()> {
    const T: &str = "graph_json";
    let g = tiny_graph()?;
    c.put(T, "tiny.json", g.to_json_string(&SaveOptions { include_clouds: true, pretty: false })?)?;
    c.put(T, "tiny_no_clouds.json", g.to_json_string(&SaveOptions { include_clouds: false, pretty: true })?)?;
    let empty = SceneGraph::new(GraphConfig::default())?;
    c.put(T, "empty.json", empty.to_json_string(&SaveOptions::default())?)?;
    // Found by fuzzing: an up vector whose norm overflows loaded, then saved as [0, 0, 0].
    c.put(T, "regress_up_overflow.json", include_str!("regress_up_overflow.json").trim_end())?;
    Ok(())
}

fn ply(c: &mut Corpus) -> Res<()> {
    const T: &str = "ply";
    let mut coloured = grid_cloud([0.0, 0.0, 0.0], 2, [255, 0, 7]);
    coloured.points.push(Point3::new(f32::NAN, 0.0, f32::INFINITY));
    coloured.colors.push([1, 2, 3]);
    let mut out = Vec::new();
    zing3d_geometry::write_ply(&mut out, &coloured, &["zing3d seed"])?;
    c.put(T, "binary_le_colour", out)?;
    let plain = PointCloud::from_points(vec![Point3::new(0.0, 1.0, 2.0), Point3::new(-1.0, 0.5, 3.0)]);
    let mut out = Vec::new();
    zing3d_geometry::write_ply(&mut out, &plain, &[])?;
    c.put(T, "binary_le_plain", out)?;
    // The graph's export: objects' clouds and their boxes as edges, ASCII and binary.
    let g = tiny_graph()?;
    for (name, encoding, include_boxes) in
        [("graph_ascii", PlyEncoding::Ascii, true), ("graph_binary", PlyEncoding::BinaryLittleEndian, false)]
    {
        let mut out = Vec::new();
        g.write_ply(&mut out, &PlyOptions { color_mode: PlyColorMode::Original, include_boxes, encoding })?;
        c.put(T, name, out)?;
    }
    c.put(
        T,
        "ascii_mesh",
        "ply\nformat ascii 1.0\ncomment a mesh\nobj_info made by hand\nelement vertex 2\nproperty double x\n\
         property double y\nproperty double z\nproperty float nx\nproperty uchar red\nproperty uchar green\n\
         property uchar blue\nelement face 1\nproperty list uchar int vertex_indices\nend_header\n\
         1 2 3 0.5 10 20 30\n4 5 6 0.5 40 50 60\n3 0 1 1\n",
    )?;
    // Big-endian: a list property before the coordinates, mixed scalar types.
    let mut be = b"ply\nformat binary_big_endian 1.0\nelement vertex 2\nproperty list uchar ushort idx\n\
property short s\nproperty double x\nproperty float y\nproperty int z\nproperty char c\nproperty uint u\n\
end_header\n"
        .to_vec();
    for i in 0..2u8 {
        be.push(2);
        be.extend_from_slice(&[0, i, 0, i + 1]);
        be.extend_from_slice(&(-3i16).to_be_bytes());
        be.extend_from_slice(&(f64::from(i) + 0.5).to_be_bytes());
        be.extend_from_slice(&1.25f32.to_be_bytes());
        be.extend_from_slice(&(-7i32).to_be_bytes());
        be.push(0xff);
        be.extend_from_slice(&9u32.to_be_bytes());
    }
    c.put(T, "binary_be_mixed", be)?;
    Ok(())
}

// ---------------------------------------------------------------------------------------------
// NumPy arrays

/// An `.npy` file: `major` 1 (u16 header length) or 2/3 (u32), the header padded to 64 bytes.
fn npy_file(major: u8, descr: &str, shape: &[usize], body: &[u8]) -> Vec<u8> {
    let shape_text = match shape {
        [n] => format!("({n},)"),
        s => format!("({})", s.iter().map(ToString::to_string).collect::<Vec<_>>().join(", ")),
    };
    let mut header = format!("{{'descr': '{descr}', 'fortran_order': False, 'shape': {shape_text}, }}");
    let prefix = if major == 1 { 10 } else { 12 };
    while (prefix + header.len() + 1) % 64 != 0 {
        header.push(' ');
    }
    header.push('\n');
    let mut out = b"\x93NUMPY".to_vec();
    out.extend_from_slice(&[major, 0]);
    if major == 1 {
        out.extend_from_slice(&u16::try_from(header.len()).unwrap_or(u16::MAX).to_le_bytes());
    } else {
        out.extend_from_slice(&u32::try_from(header.len()).unwrap_or(u32::MAX).to_le_bytes());
    }
    out.extend_from_slice(header.as_bytes());
    out.extend_from_slice(body);
    out
}

/// An `.npy` header whose dtype starts with `é` (two bytes in UTF-8).
fn regress_multibyte_dtype() -> Vec<u8> {
    let header = "{'descr':'\u{e9}','fortran_order':False,'shape':()}";
    let mut out = b"\x93NUMPY\x01\x00".to_vec();
    out.extend_from_slice(&u16::try_from(header.len()).unwrap_or(u16::MAX).to_le_bytes());
    out.extend_from_slice(header.as_bytes());
    out
}

fn le_f32(v: &[f32]) -> Vec<u8> {
    v.iter().flat_map(|x| x.to_le_bytes()).collect()
}

fn npy(c: &mut Corpus) -> Res<()> {
    const T: &str = "npy";
    let rgb: Vec<u8> = (0..18).collect();
    c.put(T, "u1_hwc", npy_file(1, "|u1", &[2, 3, 3], &rgb))?;
    c.put(T, "f4_hw", npy_file(1, "<f4", &[2, 3], &le_f32(&[0.5, 1.0, 1.5, 0.0, f32::NAN, 4.0])))?;
    c.put(T, "u2_be", npy_file(1, ">u2", &[2, 2], &[0, 1, 0x13, 0x88, 0xff, 0xff, 0, 0]))?;
    c.put(T, "u4_1d", npy_file(1, "<u4", &[3], &[1, 0, 0, 0, 2, 0, 0, 0, 0xff, 0xff, 0xff, 0xff]))?;
    c.put(T, "i4", npy_file(1, "<i4", &[1, 2], &[0xff, 0xff, 0xff, 0xff, 5, 0, 0, 0]))?;
    c.put(
        T,
        "f8_v2",
        npy_file(2, "<f8", &[1, 2], &[1.5f64.to_le_bytes(), (-0.25f64).to_le_bytes()].concat()),
    )?;
    c.put(T, "b1_v3", npy_file(3, "|b1", &[4], &[0, 1, 1, 0]))?;
    c.put(T, "scalar", npy_file(1, "<f4", &[], &le_f32(&[2.5])))?;
    c.put(T, "empty", npy_file(1, "<u2", &[0, 5], &[]))?;
    let mut dq = npy_file(1, "<f4", &[1, 1], &le_f32(&[1.0]));
    let header_end = 10;
    let text = String::from_utf8_lossy(&dq[header_end..]).replace('\'', "\"");
    dq.truncate(header_end);
    dq.extend_from_slice(text.as_bytes());
    c.put(T, "double_quotes", dq)?;
    // Found by fuzzing: a dtype starting with a multi-byte character (a panic, now an error).
    c.put(T, "regress_multibyte_dtype", regress_multibyte_dtype())?;
    Ok(())
}

// ---------------------------------------------------------------------------------------------
// Images

fn encode(img: &DynamicImage, format: ImageFormat) -> Res<Vec<u8>> {
    let mut out = Cursor::new(Vec::new());
    img.write_to(&mut out, format)?;
    Ok(out.into_inner())
}

/// `depth_image` seeds: the first byte picks the encoding (see the target), the rest is the file.
fn depth_image(c: &mut Corpus) -> Res<()> {
    const T: &str = "depth_image";
    let depth16: ImageBuffer<Luma<u16>, Vec<u16>> =
        ImageBuffer::from_fn(4, 3, |x, y| Luma([if x == y { 0 } else { (1000 * (x + 1) + y) as u16 }]));
    let mut depth16 = DynamicImage::ImageLuma16(depth16);
    let png16 = encode(&depth16, ImageFormat::Png)?;
    c.put(T, "0_png16", [&[0u8][..], &png16].concat())?;
    if let DynamicImage::ImageLuma16(d) = &mut depth16 {
        d.put_pixel(3, 2, Luma([65535]));
    }
    c.put(T, "1_png16_invalid", [&[1u8][..], &encode(&depth16, ImageFormat::Png)?].concat())?;
    let grey8 = DynamicImage::ImageLuma8(GrayImage::from_fn(3, 2, |x, _| Luma([x as u8 * 50])));
    c.put(T, "0_png8", [&[0u8][..], &encode(&grey8, ImageFormat::Png)?].concat())?;
    let metres = le_f32(&[0.0, 1.25, 2.5, f32::NAN, -1.0, 3.0]);
    c.put(T, "2_npy_f4", [&[2u8][..], &npy_file(1, "<f4", &[2, 3], &metres)].concat())?;
    c.put(
        T,
        "3_npy_u2",
        [&[3u8][..], &npy_file(1, "<u2", &[2, 2], &[0, 0, 0xe8, 0x03, 0xff, 0xff, 1, 0])].concat(),
    )?;
    c.put(
        T,
        "2_npy_f8",
        [&[2u8][..], &npy_file(1, "<f8", &[1, 2], &[1.0f64.to_le_bytes(), 2.0f64.to_le_bytes()].concat())]
            .concat(),
    )?;
    c.put(T, "2_npy_3d", [&[2u8][..], &npy_file(1, "|u1", &[1, 1, 3], &[1, 2, 3])].concat())?;
    c.put(T, "2_regress_multibyte_dtype", [&[2u8][..], &regress_multibyte_dtype()].concat())?;
    Ok(())
}

/// `color_image` seeds: the first byte picks the encoding (see the target), the rest is the file.
fn color_image(c: &mut Corpus) -> Res<()> {
    const T: &str = "color_image";
    let rgb = ImageBuffer::from_fn(4, 3, |x, y| Rgb([(x * 60) as u8, (y * 80) as u8, 128]));
    let rgb = DynamicImage::ImageRgb8(rgb);
    c.put(T, "0_png_rgb", [&[0u8][..], &encode(&rgb, ImageFormat::Png)?].concat())?;
    let rgba = DynamicImage::ImageRgba8(ImageBuffer::from_fn(3, 3, |x, y| {
        Rgba([x as u8 * 80, y as u8 * 80, 9, 200])
    }));
    c.put(T, "0_png_rgba", [&[0u8][..], &encode(&rgba, ImageFormat::Png)?].concat())?;
    let grey = DynamicImage::ImageLuma8(GrayImage::from_fn(3, 2, |x, y| Luma([(x * 70 + y) as u8])));
    c.put(T, "0_png_grey", [&[0u8][..], &encode(&grey, ImageFormat::Png)?].concat())?;
    let grey_alpha =
        DynamicImage::ImageLumaA8(ImageBuffer::from_fn(2, 2, |x, _| LumaA([x as u8 * 100, 255])));
    c.put(T, "0_png_grey_alpha", [&[0u8][..], &encode(&grey_alpha, ImageFormat::Png)?].concat())?;
    let rgb16 = DynamicImage::ImageRgb16(ImageBuffer::from_fn(2, 2, |x, y| {
        Rgb([x as u16 * 30000, y as u16 * 30000, 7])
    }));
    c.put(T, "0_png_rgb16", [&[0u8][..], &encode(&rgb16, ImageFormat::Png)?].concat())?;
    let rgb8x8 = DynamicImage::ImageRgb8(ImageBuffer::from_fn(8, 8, |x, y| {
        Rgb([(x * 30) as u8, (y * 30) as u8, 200])
    }));
    c.put(T, "0_jpeg_rgb", [&[0u8][..], &encode(&rgb8x8, ImageFormat::Jpeg)?].concat())?;
    let grey8x8 = DynamicImage::ImageLuma8(GrayImage::from_fn(8, 8, |x, y| Luma([(x * y * 4) as u8])));
    c.put(T, "0_jpeg_grey", [&[0u8][..], &encode(&grey8x8, ImageFormat::Jpeg)?].concat())?;
    let px: Vec<u8> = (0..36).collect();
    c.put(T, "1_npy_hw3", [&[1u8][..], &npy_file(1, "|u1", &[3, 4, 3], &px)].concat())?;
    let px4: Vec<u8> = (0..32).collect();
    c.put(T, "1_npy_hw4", [&[1u8][..], &npy_file(1, "|u1", &[2, 4, 4], &px4)].concat())?;
    c.put(T, "1_npy_f4", [&[1u8][..], &npy_file(1, "<f4", &[1, 1, 3], &le_f32(&[1.0, 2.0, 3.0]))].concat())?;
    c.put(T, "1_regress_multibyte_dtype", [&[1u8][..], &regress_multibyte_dtype()].concat())?;
    Ok(())
}

// ---------------------------------------------------------------------------------------------
// Dataset text files

fn trajectory(c: &mut Corpus) -> Res<()> {
    const T: &str = "trajectory";
    c.put(
        T,
        "open3d_trajectory.log",
        "0 0 1\n1.0 0.0 0.0 0.5\n0.0 1.0 0.0 -0.25\n0.0 0.0 1.0 1.5\n0.0 0.0 0.0 1.0\n\
         1 1 2\n0.9998 -0.0175 0.0 0.51\n0.0175 0.9998 0.0 -0.2\n0 0 1 1.5\n0 0 0 1\n",
    )?;
    c.put(
        T,
        "tum_groundtruth.txt",
        "# ground truth trajectory\n# file: 'seed.bag'\n# timestamp tx ty tz qx qy qz qw\n\
         1305031102.1758 1.3405 0.6266 1.6575 0.6574 0.6126 -0.2949 -0.3248\n\
         1305031102.2158 1.3303 0.6256 1.6464 0.6579 0.6161 -0.2932 -0.3189\n\
         1305031102.2556 1.3160 0.6254 1.6302 0.6609 0.6176 -0.2884 -0.3127\n",
    )?;
    let manifest = json!({
        "format": "zing3d-manifest",
        "version": 1,
        "camera": {
            "width": 640, "height": 480, "fx": 525.0, "fy": 525.0, "cx": 319.5, "cy": 239.5,
            "depth_scale": 1000.0, "depth_invalid": 65535, "pose_convention": "opencv", "up": [0.0, 0.0, 1.0]
        },
        "frames": [
            {"color": "rgb/000000.png", "depth": "depth/000000.png", "instances": "instance/000000.png",
             "timestamp": 0.0,
             "world_from_camera": [1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1]},
            {"color": "rgb/000001.jpg", "depth": "depth/000001.npy", "timestamp": 0.033,
             "position": [0.1, 0.0, 1.2], "orientation_xyzw": [0.0, 0.0, 0.0, 1.0]}
        ]
    });
    c.put(T, "manifest.json", serde_json::to_string_pretty(&manifest)?)?;
    let hfov = json!({
        "format": "zing3d-manifest", "version": 1,
        "camera": {"width": 320, "height": 240, "hfov_deg": 90.0, "pose_convention": "opengl"},
        "frames": [{"color": "c.png", "depth": "d.png", "world_from_camera": [1, 0, 0]}]
    });
    c.put(T, "manifest_hfov.json", hfov.to_string())?;
    c.put(
        T,
        "manifest.toml",
        "format = \"zing3d-manifest\"\nversion = 1\n[camera]\nwidth = 640\nheight = 480\nfx = 525.0\nfy = 525.0\n\
         depth_scale = 5000.0\npose_convention = \"paper\"\n[[frames]]\ncolor = \"rgb/0.png\"\ndepth = \"depth/0.png\"\n\
         position = [0.0, 0.0, 0.0]\norientation_xyzw = [0.0, 0.0, 0.0, 1.0]\n",
    )?;
    Ok(())
}

// ---------------------------------------------------------------------------------------------
// Pipeline checkpoints

/// A checkpoint in the pipeline's format, its parts made from the pipeline's own types (run
/// identity, the mapper's state after resuming the tiny graph, chunk records), embedding the tiny graph.
/// Only the top-level keys are written by hand (the file struct is private).
fn checkpoint(c: &mut Corpus) -> Res<()> {
    use zing3d_mapping::{CentroidEvidence, Mapper, MappingConfig, ObjectUncertainty};
    use zing3d_pipeline::{CHECKPOINT_FORMAT, CHECKPOINT_VERSION, ChunkRecord, FrameSelection, RunIdentity};
    const T: &str = "checkpoint";
    let g = tiny_graph()?;
    let graph: serde_json::Value =
        serde_json::from_str(&g.to_json_string(&SaveOptions { include_clouds: true, pretty: false })?)?;
    let ids: Vec<_> = g.object_ids().collect();
    let mapping = MappingConfig::default();
    let mut mapping_json = serde_json::to_value(&mapping)?;
    if let Some(m) = mapping_json.as_object_mut() {
        m.remove("explain");
    }
    let run = RunIdentity {
        zing3d_version: "0.1.0".into(),
        dataset_format: "synthetic".into(),
        frames: 6,
        first_frame: "000000".into(),
        last_frame: "000005".into(),
        frames_selected: FrameSelection { stride: 1, start: 0, end: None, max_frames: Some(6) },
        chunk_size: 3,
        prompt_version: "chunk_2dsg.v1".into(),
        vlm_backend: "replay".into(),
        vlm_model: "recorded".into(),
        answer_limits: zing3d_vlm::AnswerLimits::default(),
        mapping: mapping_json,
    };
    let mapper = Mapper::resume(g, zing3d_mapping::MapperState::default(), mapping)?;
    let mut state = mapper.state().clone();
    state.chunks_done.extend([0, 1]);
    if let [first, .., last] = ids.as_slice() {
        state
            .centroid_evidence
            .insert(*first, CentroidEvidence { weight: 1500.0, weighted_sum: [52.5, 52.5, 52.5] });
        state
            .centroid_evidence
            .insert(*last, CentroidEvidence { weight: 10.0, weighted_sum: [50.1, 50.1, 0.1] });
        state.uncertainty.insert(*first, ObjectUncertainty { inv_var_sum: 400.0 });
    }
    let chunks = vec![
        ChunkRecord {
            chunk_index: 0,
            frames: vec!["000000".into(), "000001".into(), "000002".into()],
            load_s: 0.01,
            vlm_s: 1.5,
            vlm_calls: 1,
            failed: None,
            mapping: None,
            warnings: Vec::new(),
        },
        ChunkRecord {
            chunk_index: 1,
            frames: vec!["000003".into(), "000004".into(), "000005".into()],
            load_s: 0.01,
            vlm_s: 0.0,
            vlm_calls: 2,
            failed: Some("the answer was not JSON".into()),
            mapping: None,
            warnings: vec!["retried".into()],
        },
    ];
    let full = json!({"format": CHECKPOINT_FORMAT, "version": CHECKPOINT_VERSION, "run": run,
                      "state": state, "chunks": chunks, "graph": graph});
    c.put(T, "checkpoint.json", serde_json::to_string(&full)?)?;
    let empty_graph: serde_json::Value = serde_json::from_str(
        &SceneGraph::new(GraphConfig::default())?.to_json_string(&SaveOptions::default())?,
    )?;
    let fresh = json!({"format": CHECKPOINT_FORMAT, "version": CHECKPOINT_VERSION, "run": full["run"],
                       "state": zing3d_mapping::MapperState::default(), "chunks": [], "graph": empty_graph});
    c.put(T, "fresh.json", serde_json::to_string_pretty(&fresh)?)?;
    let old =
        json!({"format": CHECKPOINT_FORMAT, "state": fresh["state"], "chunks": [], "graph": empty_graph});
    c.put(T, "version1.json", old.to_string())?;
    Ok(())
}

// ---------------------------------------------------------------------------------------------
// ROS 2 bags and messages

fn ros_header(frame: &str) -> zing3d_ros::msgs::Header {
    zing3d_ros::msgs::Header { stamp_ns: 1_000_000_000, frame_id: frame.into() }
}

fn ros_image(encoding: &str, bytes_per_px: u32) -> Vec<u8> {
    let data = vec![7u8; (12 * bytes_per_px) as usize];
    zing3d_ros::msgs::encode_image(&zing3d_ros::msgs::Image {
        header: ros_header("camera_color_optical_frame"),
        height: 3,
        width: 4,
        encoding: encoding.into(),
        is_bigendian: false,
        step: 4 * bytes_per_px,
        data: &data,
    })
}

fn ros_camera_info() -> Vec<u8> {
    zing3d_ros::msgs::encode_camera_info(&zing3d_ros::msgs::CameraInfo {
        header: ros_header("camera_color_optical_frame"),
        height: 3,
        width: 4,
        distortion_model: "plumb_bob".into(),
        d: Vec::new(),
        k: [4.0, 0.0, 2.0, 0.0, 4.0, 1.5, 0.0, 0.0, 1.0],
        binning_x: 0,
        binning_y: 0,
    })
}

fn ros_tf(parent: &str, child: &str) -> Vec<u8> {
    zing3d_ros::msgs::encode_tf(&[zing3d_ros::msgs::TransformStamped {
        header: ros_header(parent),
        child_frame_id: child.into(),
        transform: zing3d_ros::msgs::Transform { translation: [0.1, 0.0, 1.0], rotation_xyzw: [0.0, 0.0, 0.0, 1.0] },
    }])
}

fn ros(c: &mut Corpus) -> Res<()> {
    let (color, depth, info, tf) = (ros_image("rgb8", 3), ros_image("16UC1", 2), ros_camera_info(), ros_tf("map", "camera_color_optical_frame"));
    for (i, payload) in [&color, &depth].into_iter().enumerate() {
        c.put("ros_message", &format!("0_image_{i}"), [[0u8].as_slice(), payload].concat())?;
    }
    c.put("ros_message", "2_camera_info", [[2u8].as_slice(), &info].concat())?;
    c.put("ros_message", "3_tf", [[3u8].as_slice(), &tf].concat())?;
    for (name, compression) in [("zstd", Some(mcap::Compression::Zstd)), ("lz4", Some(mcap::Compression::Lz4)), ("plain", None)] {
        let options = mcap::WriteOptions::new().profile("ros2").compression(compression).chunk_size(Some(256));
        let mut w = options.create(std::io::Cursor::new(Vec::new()))?;
        let channel = |w: &mut mcap::Writer<std::io::Cursor<Vec<u8>>>, topic: &str, ty: &str| -> Res<u16> {
            let schema = w.add_schema(ty, "ros2msg", b"")?;
            Ok(w.add_channel(schema, topic, "cdr", &std::collections::BTreeMap::new())?)
        };
        let ids = [
            channel(&mut w, "/camera/color/image_raw", "sensor_msgs/msg/Image")?,
            channel(&mut w, "/camera/depth/image_raw", "sensor_msgs/msg/Image")?,
            channel(&mut w, "/camera/depth/camera_info", "sensor_msgs/msg/CameraInfo")?,
            channel(&mut w, "/tf_static", "tf2_msgs/msg/TFMessage")?,
        ];
        for (seq, (id, payload)) in ids.iter().zip([&color, &depth, &info, &tf]).enumerate() {
            let header = mcap::records::MessageHeader { channel_id: *id, sequence: seq as u32, log_time: 1_000_000_000, publish_time: 1_000_000_000 };
            w.write_to_known_channel(&header, payload)?;
        }
        w.finish()?;
        c.put("rosbag", &format!("bag_{name}.mcap"), w.into_inner().into_inner())?;
    }
    Ok(())
}
