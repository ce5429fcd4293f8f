//! Tests over the reviewer ground truth of `icl_livingroom1` in `../shared/data`.

use std::path::PathBuf;

use nalgebra::Point3;
use zing3d_datasets::{ReadOptions, open};
use zing3d_eval::{
    BoxTestOutcome, DEFAULT_GROW_FRACTION, Inventory, cameras_from_dataset, centroid_box_agreement,
    evaluate_inventory, load_reference_chunks,
};
use zing3d_geometry::Aabb;
use zing3d_graph::{GraphConfig, ObjectGeometry, ObjectNode, SceneGraph};
use zing3d_scene2d::{BoxConvention, BoxOutcome, ImageSizes, PixelBox, pixel_box_from_model};

use zing3d_testdata::data_dir;

fn reference_dir() -> PathBuf {
    data_dir().join("icl_livingroom1/reference_2dsg")
}

fn inventory() -> Inventory {
    Inventory::load(&reference_dir().join("inventory.json")).expect("inventory.json loads")
}

/// A graph object fixture: label, sources `(chunk, id)`, centre in world (metres).
type ObjectSpec<'a> = (&'a str, Vec<(u32, u32)>, Point3<f64>);

fn graph(objects: &[ObjectSpec]) -> SceneGraph {
    let mut g = SceneGraph::new(GraphConfig::default()).expect("default config");
    for (label, sources, c) in objects {
        let d = nalgebra::Vector3::new(0.05, 0.05, 0.05);
        let mut node = ObjectNode::new(label, ObjectGeometry::from_aabb(Aabb::new(*c - d, *c + d)));
        for &(chunk, id) in sources {
            node = node.with_source(chunk, id);
        }
        g.insert_object(node);
    }
    g
}

#[test]
fn icl_inventory_and_chunks_agree() {
    let inv = inventory();
    assert_eq!(inv.num_objects(), 5);
    assert_eq!(inv.num_members(), 19);
    assert_eq!(inv.gid_of(1, 5), Some("G5"));
    let chunks = load_reference_chunks(&reference_dir()).expect("chunks load");
    let indices: Vec<usize> = chunks.iter().map(|(i, _)| *i).collect();
    assert_eq!(indices, [0, 1, 2, 3, 4]);
    let per_chunk: Vec<usize> = chunks.iter().map(|(_, c)| c.objects.len()).collect();
    assert_eq!(per_chunk, [4, 5, 4, 3, 3]);
    // Every chunk object is in exactly one inventory entry (the brief's rule).
    for (i, c) in &chunks {
        for o in &c.objects {
            let chunk = u32::try_from(*i).expect("small index");
            assert!(inv.gid_of(chunk, o.id).is_some(), "chunk {i} object {} not in the inventory", o.id);
        }
    }
}

#[test]
fn icl_perfect_and_unmerged_graphs() {
    let inv = inventory();
    let at = Point3::origin();
    let perfect: Vec<_> = inv
        .objects()
        .iter()
        .map(|o| {
            (o.label.as_str(), o.members.iter().map(|m| (m.chunk, m.chunk_object)).collect::<Vec<_>>(), at)
        })
        .collect();
    let r = evaluate_inventory(&graph(&perfect), &inv);
    assert!(r.is_exact(), "{r}");
    assert_eq!((r.node_precision, r.recall, r.num_graph_objects), (1.0, 1.0, 5));

    // No cross-chunk association at all: one graph object per chunk object.
    let unmerged: Vec<_> = inv
        .objects()
        .iter()
        .flat_map(|o| o.members.iter().map(move |m| (o.label.as_str(), vec![(m.chunk, m.chunk_object)], at)))
        .collect();
    let r = evaluate_inventory(&graph(&unmerged), &inv);
    assert_eq!(r.num_graph_objects, 19);
    assert_eq!(r.duplicates, 14);
    assert!((r.node_precision - 5.0 / 19.0).abs() < 1e-12, "{r}");
    assert_eq!(r.recall, 1.0);
}

fn chair_box_px(chunk_box: [f64; 4]) -> PixelBox {
    match pixel_box_from_model(chunk_box, BoxConvention::GeminiYxyx1000, ImageSizes::unscaled(640, 480)) {
        BoxOutcome::Inside(b) | BoxOutcome::Clipped(b) => b,
        BoxOutcome::Dropped(why) => panic!("chair box dropped: {why}"),
    }
}

/// Back-projects the centre of the chair's box in frame 00000 with that frame's depth and pose, then
/// checks the world point lands in the chair's reviewer boxes: exactly in 00000 (same ray), and in the
/// grown boxes of the chunk's other frames (checks the poses and the box conversion together).
#[test]
fn icl_chair_point_projects_into_its_reviewer_boxes() {
    let dataset = open(&data_dir().join("icl_livingroom1"), &ReadOptions { stride: 5, ..Default::default() })
        .expect("icl_livingroom1 opens");
    assert_eq!(dataset.entries()[0].name, "00000");
    let frame = dataset.load(0).expect("frame 00000 loads");
    let chunks = load_reference_chunks(&reference_dir()).expect("chunks load");
    let chair = chunks[0].1.objects.iter().find(|o| o.id == 1).expect("chunk 0 has the chair");
    assert_eq!(chair.label, "white lounge chair");
    let b = chair_box_px(chair.boxes[0].box_2d);
    // Box centre in continuous pixels -> pixel-centre coordinates.
    let (u, v) = ((b.x_min + b.x_max) / 2.0 - 0.5, (b.y_min + b.y_max) / 2.0 - 0.5);
    let depth_m = frame.depth.get(u.round() as u32, v.round() as u32).expect("pixel inside the image");
    assert!(depth_m > 0.1 && depth_m < 10.0, "no valid depth at the chair's box centre: {depth_m}");
    let point_in_world =
        frame.world_from_camera.transform_point(&frame.intrinsics.unproject(u, v, f64::from(depth_m)));

    let cameras = cameras_from_dataset(&dataset);
    let (k, world_from_camera) = cameras("00000").expect("frame 00000 has a camera");
    assert!(cameras("00001").is_none(), "stride 5 skips 00001");
    let px = k.project(&world_from_camera.inverse_transform_point(&point_in_world)).expect("in front");
    assert!((px.x - u).abs() < 1e-6 && (px.y - v).abs() < 1e-6, "{px:?} vs ({u}, {v})");

    let inv = inventory();
    let g = graph(&[("white lounge chair", vec![(0, 1)], point_in_world)]);
    let agreement = centroid_box_agreement(&g, &inv, &chunks, &cameras, DEFAULT_GROW_FRACTION);
    let g1 = agreement.iter().find(|a| a.gid == "G1").expect("G1 reported");
    // Only the chunk-0 member is held by the graph: its 10 boxes are tested, the rest are not.
    assert_eq!(g1.boxes_tested, 10, "{g1}");
    assert_eq!(g1.tests[0].frame, "00000");
    assert_eq!(g1.tests[0].outcome, BoxTestOutcome::Hit);
    assert_eq!(g1.hits, 10, "a point on the chair stays in its grown boxes over chunk 0: {g1:#?}");
    assert_eq!(g1.count(BoxTestOutcome::NoGraphObject), g1.tests.len() - 10);
    // The other gids have no graph object at all.
    assert!(agreement.iter().filter(|a| a.gid != "G1").all(|a| a.boxes_tested == 0));
}

#[test]
fn icl_reference_relations_lift_to_gids() {
    let inv = inventory();
    let chunks = load_reference_chunks(&reference_dir()).expect("chunks load");
    let at = Point3::origin();
    let perfect: Vec<_> = inv
        .objects()
        .iter()
        .map(|o| {
            (o.label.as_str(), o.members.iter().map(|m| (m.chunk, m.chunk_object)).collect::<Vec<_>>(), at)
        })
        .collect();
    let mut g = graph(&perfect);
    let ids: Vec<_> = g.object_ids().collect();
    // G1 (chair) left of G3 (cabinet), as chunk 0 says.
    g.add_relation(ids[0], "left of", ids[2], 1).expect("objects exist");
    let checks = zing3d_eval::reference_edge_checks(&g, &inv, &chunks);
    let chair_cabinet = checks
        .iter()
        .find(|c| {
            (c.subject_gid.as_str(), c.predicate.as_str(), c.object_gid.as_str()) == ("G1", "left of", "G3")
        })
        .expect("chunk 0 states the chair is left of the cabinet");
    assert!(chair_cabinet.chunks.contains(&0));
    assert_eq!(chair_cabinet.status, Some(zing3d_graph::CheckStatus::Unchecked));
    assert!(checks.iter().filter(|c| c.status.is_some()).count() >= 1);
    assert!(checks.iter().all(|c| c.subject_gid != c.object_gid));
}
