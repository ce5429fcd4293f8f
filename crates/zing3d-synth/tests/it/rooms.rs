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
    let dataset = root.path().join("dataset");
    let cfg = SynthConfig { seed, rooms, frames, width: 320, height: 240, ..SynthConfig::default() };
    write_dataset(&cfg, &dataset, &mut |_, _| {}).unwrap();
    let sim = Arc::new(SimVlm::open(&dataset, SimProfile::with_noise(1.0, 0)).unwrap());
    let vlm = zing3d_vlm::VlmConfig::default()
        .resolve(&zing3d_vlm::VlmOverrides {
            backend: Some("sim".into()),
            no_cache: true,
            ..Default::default()
        })
        .unwrap();
    let options = BuildOptions {
        backend: Some(Arc::clone(&sim) as Arc<dyn zing3d_vlm::VlmBackend>),
        write_viewer: false,
        cancel: None,
        mapping,
        ..BuildOptions::new(dataset.clone(), root.path().join("out"), vlm)
    };
    let summary = zing3d_pipeline::build(&options, &mut |_| {}).unwrap();
    let graph =
        zing3d_graph::SceneGraph::from_json_str(&std::fs::read_to_string(&summary.graph_path).unwrap())
            .unwrap();
    let truth = SceneTruth::load(&dataset.join(TRUTH_FILE)).unwrap();
    (evaluate_truth(&graph, &truth, &TruthEvalConfig::default()), graph)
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
