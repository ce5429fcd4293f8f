//! Reading a ROS 2 bag against reading the folder it was recorded from: the 200 7-Scenes kitchen frames
//! (640x480), written as rosbag2 MCAP twice (raw `rgb8` + `16UC1` in zstd chunks; the original JPEG and
//! PNG files as `CompressedImage` + `compressedDepth` in lz4 chunks), with every frame's pose on `/tf`.
//!
//! Run: `cargo bench -p zing3d-datasets --bench bag`
//!
//! Prints, per source (files in the page cache): the time to open (for a bag: one pass over the file, topics chosen, colour
//! matched to depth, poses looked up), the median time to load a frame (decoded colour and depth in
//! metres), and the file size; the bag's frames are checked against the folder's first.

use std::collections::BTreeMap;
use std::io::Cursor;
use std::path::Path;
use std::time::Instant;

use zing3d_datasets::{Dataset, ReadOptions};
use zing3d_ros::msgs;

const T0_S: i32 = 1_700_000_000;

fn write_bag(folder: &Dataset, out: &Path, compressed_bag: bool) -> u64 {
    let compression = if compressed_bag { mcap::Compression::Lz4 } else { mcap::Compression::Zstd };
    let options = mcap::WriteOptions::new().profile("ros2").compression(Some(compression));
    let mut writer = options.create(Cursor::new(Vec::new())).expect("writer");
    let mut channel = |topic: &str, ty: &str| {
        let schema = writer.add_schema(ty, "ros2msg", b"").expect("schema");
        writer.add_channel(schema, topic, "cdr", &BTreeMap::new()).expect("channel")
    };
    let image = if compressed_bag { "sensor_msgs/msg/CompressedImage" } else { "sensor_msgs/msg/Image" };
    let (color, depth) = if compressed_bag {
        ("/camera/color/image_raw/compressed", "/camera/aligned_depth_to_color/image_raw/compressedDepth")
    } else {
        ("/camera/color/image_raw", "/camera/aligned_depth_to_color/image_raw")
    };
    let ids = [
        channel(color, image),
        channel(depth, image),
        channel("/camera/aligned_depth_to_color/camera_info", "sensor_msgs/msg/CameraInfo"),
        channel("/tf", "tf2_msgs/msg/TFMessage"),
    ];
    let k = folder.intrinsics();
    for i in 0..folder.len() {
        let frame = folder.load(i).expect("folder frame");
        let stamp_ns = i64::from(T0_S) * 1_000_000_000 + i as i64 * 100_000_000;
        let header = |frame_id: &str| msgs::Header { stamp_ns, frame_id: frame_id.into() };
        let camera = header("camera_color_optical_frame");
        let (color_file, depth_file) = (std::fs::read(&frame.color_path).expect("colour"), {
            let mut png = vec![1, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0];
            png.extend(std::fs::read(&frame.depth_path).expect("depth"));
            png
        });
        let mm: Vec<u8> =
            frame.depth.as_slice().iter().flat_map(|d| ((d * 1000.0).round() as u16).to_le_bytes()).collect();
        let raw = |encoding: &str, step: u32, data: &[u8]| {
            msgs::encode_image(&msgs::Image {
                header: camera.clone(),
                height: k.height,
                width: k.width,
                encoding: encoding.into(),
                is_bigendian: false,
                step,
                data,
            })
        };
        let compressed = |format: &str, data: &[u8]| {
            msgs::encode_compressed_image(&msgs::CompressedImage {
                header: camera.clone(),
                format: format.into(),
                data,
            })
        };
        let (color_msg, depth_msg) = if compressed_bag {
            (compressed("jpeg", &color_file), compressed("16UC1; compressedDepth png", &depth_file))
        } else {
            (raw("rgb8", k.width * 3, frame.color.as_raw()), raw("16UC1", k.width * 2, &mm))
        };
        let info = msgs::encode_camera_info(&msgs::CameraInfo {
            header: camera.clone(),
            height: k.height,
            width: k.width,
            distortion_model: "plumb_bob".into(),
            d: Vec::new(),
            k: [k.fx, 0.0, k.cx, 0.0, k.fy, k.cy, 0.0, 0.0, 1.0],
            binning_x: 0,
            binning_y: 0,
        });
        let p = frame.world_from_camera;
        let q = p.rotation;
        let tf = msgs::encode_tf(&[msgs::TransformStamped {
            header: header("map"),
            child_frame_id: "camera_color_optical_frame".into(),
            transform: msgs::Transform {
                translation: [p.translation.x, p.translation.y, p.translation.z],
                rotation_xyzw: [q.i, q.j, q.k, q.w],
            },
        }]);
        let messages = [color_msg, depth_msg, info, tf];
        let time = stamp_ns as u64;
        for (seq, (id, payload)) in ids.iter().zip(&messages).enumerate() {
            let head = mcap::records::MessageHeader {
                channel_id: *id,
                sequence: seq as u32,
                log_time: time,
                publish_time: time,
            };
            writer.write_to_known_channel(&head, payload).expect("message");
        }
    }
    writer.finish().expect("finish");
    let bytes = writer.into_inner().into_inner();
    std::fs::write(out, &bytes).expect("write the bag");
    bytes.len() as u64
}

fn median_ms(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

/// Opens `path`, loads every frame; (open ms, median load ms per frame, the frames).
fn timed(path: &Path) -> (f64, f64, Dataset) {
    let start = Instant::now();
    let dataset = zing3d_datasets::open(path, &ReadOptions::default()).expect("opens");
    let open_ms = start.elapsed().as_secs_f64() * 1000.0;
    let loads = (0..dataset.len())
        .map(|i| {
            let t = Instant::now();
            dataset.load(i).expect("loads");
            t.elapsed().as_secs_f64() * 1000.0
        })
        .collect();
    (open_ms, median_ms(loads), dataset)
}

fn main() {
    let root = zing3d_testdata_dir().join("7scenes_redkitchen");
    let folder = zing3d_datasets::open(&root, &ReadOptions::default()).expect("the 7-Scenes kitchen");
    let tmp = tempfile::tempdir().expect("a temporary folder");
    println!("7-Scenes redkitchen, {} frames of 640x480", folder.len());
    println!("{:28} {:>9} {:>16} {:>9}", "source", "open ms", "load ms/frame", "MB");
    // Once to bring the files into the page cache (the bags are written from them too), then timed.
    let _ = timed(&root);
    let (open_ms, load_ms, _) = timed(&root);
    println!("{:28} {:>9.1} {:>16.2} {:>9}", "folder (JPEG + PNG files)", open_ms, load_ms, "-");
    for (name, compressed) in [("bag raw (zstd)", false), ("bag compressed (lz4)", true)] {
        let path = tmp.path().join(format!("{}.mcap", if compressed { "compressed" } else { "raw" }));
        let size = write_bag(&folder, &path, compressed);
        let (open_ms, load_ms, bag) = timed(&path);
        assert_eq!(bag.len(), folder.len());
        let (a, b) = (folder.load(7).expect("frame"), bag.load(7).expect("frame"));
        assert_eq!(a.depth.width(), b.depth.width());
        if compressed {
            assert!(a.color == b.color, "the same JPEG decodes to the same pixels");
        }
        let off = (a.world_from_camera.translation.vector - b.world_from_camera.translation.vector).norm();
        assert!(off < 1e-9, "poses agree: {off}");
        println!("{name:28} {open_ms:>9.1} {load_ms:>16.2} {:>9.1}", size as f64 / 1e6);
    }
}

/// `../shared/data`, as the tests find it.
fn zing3d_testdata_dir() -> std::path::PathBuf {
    zing3d_testdata::data_dir()
}
