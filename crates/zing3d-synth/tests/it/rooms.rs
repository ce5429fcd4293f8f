//! Rooms from the map, end to end: a synthetic house rendered, built with the simulated VLM, and its
//! rooms, doorways and object placement scored against the exact truth.

use std::sync::Arc;

use zing3d_eval::{SceneTruth, TruthEvalConfig, TruthReport, evaluate_truth};
use zing3d_mapping::MappingConfig;
use zing3d_pipeline::BuildOptions;
use zing3d_synth::{SimProfile, SimVlm, SynthConfig, TRUTH_FILE, write_dataset};

/// Renders a house and builds it with `mapping`; returns the score and the graph.
fn built(
    seed: u64,
    rooms: usize,
    frames: usize,
    mapping: MappingConfig,
) -> (TruthReport, zing3d_graph::SceneGraph) {
    let root = tempfile::tempdir().unwrap();
    let cfg = SynthConfig { seed, rooms, frames, width: 320, height: 240, ..SynthConfig::default() };
    let (r, graph, _) = built_in(root.path(), &cfg, mapping);
    (r, graph)
}

/// [`built`] of any house, in `root` (`dataset/`, `out/`); also returns the truth.
fn built_in(
    root: &std::path::Path,
    cfg: &SynthConfig,
    mapping: MappingConfig,
) -> (TruthReport, zing3d_graph::SceneGraph, SceneTruth) {
    let dataset = root.join("dataset");
    write_dataset(cfg, &dataset, &mut |_, _| {}).unwrap();
    let sim = Arc::new(SimVlm::open(&dataset, SimProfile::with_noise(1.0, 0)).unwrap());
    let vlm = zing3d_vlm::VlmConfig::default().resolve_sim().unwrap();
    let options = BuildOptions {
        backend: Some(Arc::clone(&sim) as Arc<dyn zing3d_vlm::VlmBackend>),
        write_viewer: false,
        cancel: None,
        mapping,
        ..BuildOptions::new(dataset.clone(), root.join("out"), vlm)
    };
    let summary = zing3d_pipeline::build(&options, &mut |_| {}).unwrap();
    let graph =
        zing3d_graph::SceneGraph::from_json_str(&std::fs::read_to_string(&summary.graph_path).unwrap())
            .unwrap();
    let truth = SceneTruth::load(&dataset.join(TRUTH_FILE)).unwrap();
    (evaluate_truth(&graph, &truth, &TruthEvalConfig::default()), graph, truth)
}

#[test]
fn a_house_is_cut_into_its_rooms_at_its_doors() {
    let (r, graph) = built(3, 4, 150, MappingConfig::default());
    assert_eq!(r.room_count, r.truth_room_count, "{r:?}");
    let iou = r.room_iou_median.unwrap();
    assert!(iou >= 0.8, "room IoU median {iou}");
    assert_eq!(r.room_type_precision, Some(1.0));
    assert!(r.doorway_recall.unwrap() >= 0.99 && r.doorway_precision.unwrap() >= 0.99, "{r:?}");
    assert!(r.object_in_room_accuracy.unwrap() >= 0.9, "{:?}", r.object_in_room_accuracy);
    assert_eq!((r.floors, r.truth_floors), (1, 1));
    // Every room has an outline, and adjacency is the doorways.
    assert!(graph.rooms().all(|(_, room)| room.region.is_some()));
    assert_eq!(graph.room_adjacencies().count(), graph.doorways().count());
    // Doorways are about as wide as the doors (0.9 m).
    for (_, d) in graph.doorways() {
        assert!((d.width_m - 0.9).abs() <= 0.25, "doorway {} m", d.width_m);
    }
}

#[test]
fn with_rooms_from_the_map_off_the_vlm_rooms_have_no_outline() {
    let mut mapping = MappingConfig::default();
    mapping.rooms.from_map = false;
    let (r, graph) = built(2, 2, 60, mapping);
    assert!(graph.num_rooms() >= 1);
    assert!(graph.rooms().all(|(_, room)| room.region.is_none()));
    assert_eq!(graph.doorways().count(), 0);
    assert_eq!(r.floors, 0, "no region, no storey");
}

#[test]
fn a_two_storey_house_has_two_floors_with_their_rooms_maps_and_the_stairs_between() {
    let root = tempfile::tempdir().unwrap();
    let cfg = SynthConfig {
        seed: 2,
        rooms: 2,
        floors: 2,
        frames: 200,
        width: 320,
        height: 240,
        ..SynthConfig::default()
    };
    let (r, graph, truth) = built_in(root.path(), &cfg, MappingConfig::default());
    assert_eq!((r.floors, r.truth_floors), (2, 2), "{r:?}");
    assert_eq!(r.room_count, r.truth_room_count, "{r:?}");
    assert!(r.object_in_room_accuracy.unwrap() >= 0.9, "{:?}", r.object_in_room_accuracy);
    // The floor layer: two storeys at the truth's heights, every room on one, as many as the truth's.
    let floors = graph.floors();
    assert_eq!(floors.len(), 2);
    for (f, t) in floors.iter().zip(&truth.floors) {
        assert!((f.height_m - t.floor_height_m).abs() < 0.1, "{f:?} vs {t:?}");
        let ours = graph.rooms().filter(|(_, room)| room.floor == Some(f.index)).count();
        let theirs = truth.rooms.iter().filter(|room| room.floor == t.index).count();
        assert_eq!(ours, theirs, "rooms on floor {}", f.index);
    }
    // The stairs the camera climbed, their ends within a metre of the truth's landings.
    let (ours, theirs) = (graph.stairs(), &truth.stairs);
    assert_eq!((ours.len(), theirs.len()), (1, 1), "{ours:?}");
    let near = |a: &zing3d_geometry::nalgebra::Point3<f64>, b: [f64; 3]| (a.x - b[0]).hypot(a.y - b[1]) < 1.0;
    assert!(near(&ours[0].bottom_in_world, theirs[0].bottom), "{ours:?} vs {theirs:?}");
    assert!(near(&ours[0].top_in_world, theirs[0].top), "{ours:?} vs {theirs:?}");
    // A map per storey, named on its floor and read back; a goal upstairs is reached over the stairs.
    let graph_path = root.path().join("out/graph.json");
    assert_eq!(
        floors.iter().map(|f| f.map.clone()).collect::<Vec<_>>(),
        [Some("map_0.yaml".into()), Some("map_1.yaml".into())]
    );
    let maps = zing3d_pipeline::read_maps_beside(&graph_path, &graph).unwrap();
    assert_eq!(maps.len(), 2);
    let upstairs =
        graph.rooms().find(|(_, room)| room.floor == Some(1)).map(|(_, room)| room.name()).unwrap();
    let start = truth.rooms.iter().find(|room| room.floor == 0).unwrap();
    let pose = zing3d_geometry::nalgebra::Point3::new(
        (start.extent_min[0] + start.extent_max[0]) / 2.0,
        (start.extent_min[1] + start.extent_max[1]) / 2.0,
        start.extent_min[2] + 1.25,
    );
    let q = zing3d_query::answer(
        &graph,
        &maps[..],
        &format!("go to the {upstairs}"),
        Some(&pose),
        &Default::default(),
    )
    .unwrap();
    assert_eq!(q.floors_on_path, [0, 1], "{q:?}");
    assert!(q.path_length_m.is_some_and(|l| l > 3.0), "{q:?}");
}
