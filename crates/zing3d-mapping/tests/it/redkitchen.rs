//! Grounding on real frames of the 7-Scenes kitchen, with hand-written boxes (`tests/data/
//! redkitchen_boxes.json`, drawn on the colour images as loosely as a reviewer draws them): the
//! grounded pixels and lifted points must lie on the object, not on the carpet or the wall behind it.

use std::collections::BTreeMap;
use std::path::PathBuf;

use serde::Deserialize;
use zing3d_datasets::{Dataset, Frame, ReadOptions};
use zing3d_geometry::nalgebra::Point3;
use zing3d_graph::SceneGraph;
use zing3d_mapping::{GroundingKind, Mapper, MappingConfig};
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
    /// The tolerances of the tests on this object, with their reason (`why` in the file).
    expect: Expect,
    views: Vec<LabelledView>,
}

/// Tolerances tuned to the fixture live in the fixture, each object's with the reason for them; a
/// field a test needs and the file lacks fails the test loudly.
#[derive(Deserialize, Default)]
#[serde(default)]
struct Expect {
    min_grounded_views: Option<usize>,
    max_background_share: Option<f64>,
    median_depth_tolerance_m: Option<f64>,
    max_floor_share: Option<f64>,
    floor_band_m: Option<f64>,
    centroid_height_m: Option<[f64; 2]>,
    densest_layer_behind_m: Option<f64>,
    grounded_views: Option<usize>,
    behind_margin_m: Option<f64>,
    max_behind_share: Option<f64>,
    clean_behind_share: Option<f64>,
    min_clean_views: Option<usize>,
    centroid_depth_m: Option<f64>,
    centroid_depth_tolerance_m: Option<f64>,
}

/// A tolerance the fixture must give.
fn given<T: Copy>(v: Option<T>, name: &str) -> T {
    v.unwrap_or_else(|| panic!("tests/data/redkitchen_boxes.json: expect.{name} is missing"))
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
    let mut m = Mapper::new(SceneGraph::new(config.graph_config(d.world_up())).unwrap(), config).unwrap();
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
    for grounding in [GroundingKind::Segments, GroundingKind::BoxDepth] {
        eprintln!("grounding {}", grounding.name());
        slatted_chair(MappingConfig { grounding, ..MappingConfig::default() });
    }
}

fn slatted_chair(config: MappingConfig) {
    let d = kitchen();
    let labelled = &boxes()["chair_a"];
    let frames = chunk(&d, 750);
    let object = chunk_object(labelled, &frames);
    let mapper = mapper_after(&d, &frames, config);
    let floor = mapper.structure().floor_m().expect("the kitchen floor is seen");
    let preview = mapper.preview_object(&object, &frames).unwrap();
    let e = &labelled.expect;
    let min_views = given(e.min_grounded_views, "min_grounded_views");
    assert!(preview.groundings.len() >= min_views, "{} of 8 views grounded", preview.groundings.len());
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
        let max_far = given(e.max_background_share, "max_background_share");
        assert!(far < max_far, "{}: {:.0}% of the chair's pixels are carpet", v.frame, 100.0 * far);
        let tolerance = given(e.median_depth_tolerance_m, "median_depth_tolerance_m");
        assert!((median - v.core_depth_m).abs() < tolerance, "{}: median depth {median:.2}", v.frame);
    }
    // The lifted chair stands on the floor, it is not the floor.
    let up = d.world_up();
    let cloud = preview.cloud.expect("lifted");
    let heights: Vec<f64> =
        cloud.points.iter().map(|p| up.height_of(&p.cast::<f64>().coords) - floor).collect();
    let band = given(e.floor_band_m, "floor_band_m");
    let on_floor = heights.iter().filter(|&&h| h < band).count() as f64 / heights.len() as f64;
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
    let max_on_floor = given(e.max_floor_share, "max_floor_share");
    assert!(on_floor < max_on_floor, "{:.0}% of the chair's points on the floor", 100.0 * on_floor);
    let [low, high] = given(e.centroid_height_m, "centroid_height_m");
    assert!((low..high).contains(&centroid_height), "centroid {centroid_height:.2} m above the floor");
}

#[test]
fn with_the_new_evidence_off_the_densest_layer_is_the_carpet() {
    // The failure the evidence guards against: in the last view the chair is a sliver in the corner,
    // and the densest depth layer of its loose box is the carpet behind it.
    let d = kitchen();
    let labelled = &boxes()["chair_a"];
    let frames = chunk(&d, 750);
    let object = chunk_object(labelled, &frames);
    let mut off = MappingConfig { grounding: GroundingKind::BoxDepth, ..MappingConfig::default() };
    off.structure.enabled = false;
    off.multiview.carving = false;
    off.multiview.layer_agreement = false;
    let mapper = mapper_after(&d, &frames, off);
    let preview = mapper.preview_object(&object, &frames).unwrap();
    let v = labelled.views.last().unwrap();
    let (i, g) = preview.groundings.iter().find(|(i, _)| frames[*i].name == v.frame).unwrap();
    let (_, median) = depth_stats(&frames[*i], &g.mask, 0.0);
    eprintln!("{}: densest layer at {median:.2} m (chair {:.2} m)", v.frame, v.core_depth_m);
    let behind = given(labelled.expect.densest_layer_behind_m, "densest_layer_behind_m");
    assert!(median > v.core_depth_m + behind, "the densest layer was the chair ({median:.2} m)");
}

#[test]
fn the_small_sign_across_the_room_is_grounded_in_front_of_the_wall() {
    for grounding in [GroundingKind::Segments, GroundingKind::BoxDepth] {
        eprintln!("grounding {}", grounding.name());
        small_sign(MappingConfig { grounding, ..MappingConfig::default() });
    }
}

fn small_sign(config: MappingConfig) {
    let d = kitchen();
    let labelled = &boxes()["shelf_sign_teal"];
    let frames = chunk(&d, 850);
    let object = chunk_object(labelled, &frames);
    let mapper = mapper_after(&d, &frames, config);
    let preview = mapper.preview_object(&object, &frames).unwrap();
    let e = &labelled.expect;
    assert_eq!(preview.groundings.len(), given(e.grounded_views, "grounded_views"));
    let mut clean = 0;
    for (i, g) in &preview.groundings {
        let v = labelled.views.iter().find(|v| v.frame == frames[*i].name).unwrap();
        // The surface behind stands 0.15-0.2 m behind the sign.
        let (far, median) =
            depth_stats(&frames[*i], &g.mask, v.core_depth_m + given(e.behind_margin_m, "behind_margin_m"));
        eprintln!("{}: {} px, median {median:.2} m, {:.0}% behind", v.frame, g.pixels, 100.0 * far);
        let tolerance = given(e.median_depth_tolerance_m, "median_depth_tolerance_m");
        assert!((median - v.core_depth_m).abs() < tolerance, "{}: median {median:.2}", v.frame);
        // Where the sign, tilted, runs in depth right up to the surface behind it (no valley in the
        // box's depths between them), the layer still spills onto it; elsewhere it must not.
        let max_far = given(e.max_behind_share, "max_behind_share");
        assert!(far < max_far, "{}: {:.0}% of the sign's pixels behind it", v.frame, 100.0 * far);
        clean += usize::from(far < given(e.clean_behind_share, "clean_behind_share"));
    }
    let min_clean = given(e.min_clean_views, "min_clean_views");
    assert!(clean >= min_clean, "only {clean} of 3 views kept off the surface behind the sign");
    let c = preview.centroid.unwrap();
    let cam = frames[4].world_from_camera.inverse() * Point3::from(c.coords);
    eprintln!("sign centroid at {:.2} m depth from the middle view; sigma {:.2} m", cam.z, preview.sigma_m);
    let (depth, tolerance) = (
        given(e.centroid_depth_m, "centroid_depth_m"),
        given(e.centroid_depth_tolerance_m, "centroid_depth_tolerance_m"),
    );
    assert!((cam.z - depth).abs() < tolerance, "centroid depth {:.2}", cam.z);
}
