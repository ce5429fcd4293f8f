//! Grounding on real frames of the 7-Scenes kitchen, with hand-written boxes (`tests/data/
//! redkitchen_boxes.json`, drawn on the colour images as loosely as a reviewer draws them): the
//! grounded pixels and lifted points must lie on the object, not on the carpet or the wall behind it.

use std::collections::BTreeMap;
use std::path::PathBuf;

use serde::Deserialize;
use zing3d_datasets::{Dataset, Frame, ReadOptions};
use zing3d_geometry::nalgebra::Point3;
use zing3d_graph::{GraphConfig, SceneGraph};
use zing3d_mapping::{Mapper, MappingConfig};
use zing3d_scene2d::{ChunkObject, ObjectView, PixelBox};

use crate::data_dir;

#[derive(Deserialize)]
struct Boxes {
    objects: Vec<LabelledObject>,
}

#[derive(Deserialize)]
struct LabelledObject {
    id: String,
    label: String,
    views: Vec<LabelledView>,
}

#[derive(Deserialize)]
struct LabelledView {
    frame: String,
    loose_box: [f64; 4],
    core_depth_m: f64,
    #[serde(default)]
    background_boxes: Vec<Background>,
}

#[derive(Deserialize)]
struct Background {
    depth_m: f64,
}

fn boxes() -> BTreeMap<String, LabelledObject> {
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("tests/data/redkitchen_boxes.json");
    let b: Boxes = serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap();
    b.objects.into_iter().map(|o| (o.id.clone(), o)).collect()
}

fn kitchen() -> Dataset {
    zing3d_datasets::open(&data_dir().join("7scenes_redkitchen"), &ReadOptions::default()).unwrap()
}

fn frame_named(d: &Dataset, name: &str) -> Frame {
    let i = d.entries().iter().position(|e| e.name == name).unwrap_or_else(|| panic!("no {name}"));
    d.load(i).unwrap()
}

/// The chunk of 10 frames (every 5th source frame) starting at `first`, e.g. `frame-000750`.
fn chunk(d: &Dataset, first: usize) -> Vec<Frame> {
    (0..10).map(|k| frame_named(d, &format!("frame-{:06}", first + 5 * k))).collect()
}

fn chunk_object(o: &LabelledObject, frames: &[Frame]) -> ChunkObject {
    ChunkObject {
        id: 1,
        label: o.label.clone(),
        description: String::new(),
        category: "furniture".into(),
        room_type: "kitchen".into(),
        views: o
            .views
            .iter()
            .map(|v| {
                let frame = frames.iter().position(|f| f.name == v.frame).unwrap();
                let [x0, y0, x1, y1] = v.loose_box;
                ObjectView {
                    frame,
                    box_2d: [0.0; 4],
                    box_px: PixelBox { x_min: x0, y_min: y0, x_max: x1, y_max: y1 },
                    mask: None,
                }
            })
            .collect(),
    }
}

/// A mapper whose structure model has seen the sequence up to and including `frames` (every 20th
/// source frame before them, as a run would have seen them all).
fn mapper_after(d: &Dataset, frames: &[Frame], config: MappingConfig) -> Mapper {
    let graph_config = GraphConfig { world_up: d.world_up(), ..Default::default() };
    let mut m = Mapper::new(SceneGraph::new(graph_config).unwrap(), config).unwrap();
    let first: usize = frames[0].name.trim_start_matches("frame-").parse().unwrap();
    let earlier: Vec<Frame> =
        (0..first).step_by(20).map(|n| frame_named(d, &format!("frame-{n:06}"))).collect();
    m.observe_structure(&earlier);
    m.observe_structure(frames);
    m
}

/// Share of a grounding's pixels whose depth is farther than `limit_m`, and their median depth.
fn depth_stats(frame: &Frame, mask: &zing3d_geometry::Mask, limit_m: f64) -> (f64, f64) {
    let mut d: Vec<f64> = Vec::new();
    for v in 0..mask.height() {
        for u in 0..mask.width() {
            if mask.get(u, v) {
                d.push(f64::from(frame.depth.get(u, v).unwrap()));
            }
        }
    }
    d.sort_by(f64::total_cmp);
    let far = d.iter().filter(|&&x| x > limit_m).count() as f64 / d.len().max(1) as f64;
    (far, d[d.len() / 2])
}

#[test]
fn the_slatted_chair_in_the_corner_is_grounded_on_the_chair_not_the_carpet() {
    let d = kitchen();
    let labelled = &boxes()["chair_a"];
    let frames = chunk(&d, 750);
    let object = chunk_object(labelled, &frames);
    let mapper = mapper_after(&d, &frames, MappingConfig::default());
    let floor = mapper.structure().floor_m().expect("the kitchen floor is seen");
    let preview = mapper.preview_object(&object, &frames).unwrap();
    assert!(preview.groundings.len() >= 6, "{} of 8 views grounded", preview.groundings.len());
    for (i, g) in &preview.groundings {
        let v = labelled.views.iter().find(|v| v.frame == frames[*i].name).unwrap();
        let carpet = v.background_boxes.iter().map(|b| b.depth_m).fold(f64::INFINITY, f64::min);
        // Halfway between the chair and the nearest carpet seen through it.
        let limit = (v.core_depth_m + carpet) / 2.0;
        let (far, median) = depth_stats(&frames[*i], &g.mask, limit);
        eprintln!(
            "{}: {} px, median {median:.2} m, {:.0}% beyond {limit:.2} m",
            v.frame,
            g.pixels,
            100.0 * far
        );
        assert!(far < 0.1, "{}: {:.0}% of the chair's pixels are carpet", v.frame, 100.0 * far);
        assert!((median - v.core_depth_m).abs() < 0.3, "{}: median depth {median:.2}", v.frame);
    }
    // The lifted chair stands on the floor, it is not the floor.
    let up = d.world_up();
    let cloud = preview.cloud.expect("lifted");
    let heights: Vec<f64> =
        cloud.points.iter().map(|p| up.height_of(&p.cast::<f64>().coords) - floor).collect();
    let on_floor = heights.iter().filter(|&&h| h < 0.05).count() as f64 / heights.len() as f64;
    let c = preview.centroid.unwrap();
    let centroid_height = up.height_of(&c.coords) - floor;
    eprintln!(
        "floor {floor:.2} m; {} points, {:.0}% on the floor; centroid {:.2} m above it; {} structural, {} carved",
        cloud.len(),
        100.0 * on_floor,
        centroid_height,
        preview.structural_voxels,
        preview.carved_voxels
    );
    assert!(on_floor < 0.05, "{:.0}% of the chair's points on the floor", 100.0 * on_floor);
    assert!((0.2..1.1).contains(&centroid_height), "centroid {centroid_height:.2} m above the floor");
}

#[test]
fn with_the_new_evidence_off_the_densest_layer_is_the_carpet() {
    // The failure the evidence guards against: in the last view the chair is a sliver in the corner,
    // and the densest depth layer of its loose box is the carpet behind it.
    let d = kitchen();
    let labelled = &boxes()["chair_a"];
    let frames = chunk(&d, 750);
    let object = chunk_object(labelled, &frames);
    let mut off = MappingConfig::default();
    off.structure.enabled = false;
    off.multiview.carving = false;
    off.multiview.layer_agreement = false;
    let mapper = mapper_after(&d, &frames, off);
    let preview = mapper.preview_object(&object, &frames).unwrap();
    let v = labelled.views.last().unwrap();
    let (i, g) = preview.groundings.iter().find(|(i, _)| frames[*i].name == v.frame).unwrap();
    let (_, median) = depth_stats(&frames[*i], &g.mask, 0.0);
    eprintln!("{}: densest layer at {median:.2} m (chair {:.2} m)", v.frame, v.core_depth_m);
    assert!(median > v.core_depth_m + 0.5, "the densest layer was the chair ({median:.2} m)");
}

#[test]
fn the_small_sign_across_the_room_is_grounded_in_front_of_the_wall() {
    let d = kitchen();
    let labelled = &boxes()["shelf_sign_teal"];
    let frames = chunk(&d, 850);
    let object = chunk_object(labelled, &frames);
    let mapper = mapper_after(&d, &frames, MappingConfig::default());
    let preview = mapper.preview_object(&object, &frames).unwrap();
    assert_eq!(preview.groundings.len(), 3);
    let mut clean = 0;
    for (i, g) in &preview.groundings {
        let v = labelled.views.iter().find(|v| v.frame == frames[*i].name).unwrap();
        // The surface behind stands 0.15-0.2 m behind the sign.
        let (far, median) = depth_stats(&frames[*i], &g.mask, v.core_depth_m + 0.1);
        eprintln!("{}: {} px, median {median:.2} m, {:.0}% behind", v.frame, g.pixels, 100.0 * far);
        assert!((median - v.core_depth_m).abs() < 0.08, "{}: median {median:.2}", v.frame);
        // Where the sign, tilted, runs in depth right up to the surface behind it (no valley in the
        // box's depths between them), the layer still spills onto it; elsewhere it must not.
        assert!(far < 0.35, "{}: {:.0}% of the sign's pixels behind it", v.frame, 100.0 * far);
        clean += usize::from(far < 0.1);
    }
    assert!(clean >= 2, "only {clean} of 3 views kept off the surface behind the sign");
    let c = preview.centroid.unwrap();
    let cam = frames[4].world_from_camera.inverse() * Point3::from(c.coords);
    eprintln!("sign centroid at {:.2} m depth from the middle view; sigma {:.2} m", cam.z, preview.sigma_m);
    assert!((cam.z - 2.49).abs() < 0.12, "centroid depth {:.2}", cam.z);
}
