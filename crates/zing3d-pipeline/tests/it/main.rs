//! Acceptance on real data: `zing3d build ../shared/data/icl_livingroom1 --stride 5
//! --vlm replay:../shared/data/icl_livingroom1/reference_2dsg` against the reviewer's inventory.
#![allow(clippy::unwrap_used)] // a test or bench fails loudly on a broken fixture

mod engine;
mod resume;
mod revisit;

use std::path::PathBuf;
use std::sync::OnceLock;

use zing3d_datasets::ReadOptions;
use zing3d_eval::{
    Inventory, centroid_box_agreement, evaluate_inventory, load_reference_chunks, relation_check,
};
use zing3d_graph::{CheckStatus, SceneGraph};
use zing3d_mapping::MappingConfig;
use zing3d_pipeline::{BuildOptions, Progress};

use zing3d_testdata::data_dir;

/// The living room's reviewer answers, replayed (no cache).
fn replay_vlm() -> zing3d_vlm::ResolvedVlmConfig {
    let answers = data_dir().join("icl_livingroom1/reference_2dsg");
    let overrides = zing3d_vlm::VlmOverrides {
        backend: Some(format!("replay:{}", answers.display())),
        no_cache: true,
        ..Default::default()
    };
    zing3d_vlm::VlmConfig::default().resolve(&overrides).unwrap()
}

/// The living room built once per test binary: `zing3d build` of every 5th frame, chunks of 10,
/// replayed reviewer answers, into a folder of the test target directory.
struct LivingRoom {
    graph: SceneGraph,
    summary: zing3d_pipeline::BuildSummary,
    out: PathBuf,
}

fn living_room() -> &'static LivingRoom {
    static BUILT: OnceLock<LivingRoom> = OnceLock::new();
    BUILT.get_or_init(|| {
        let out = PathBuf::from(env!("CARGO_TARGET_TMPDIR"))
            .join(format!("pipeline-living-room-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&out);
        let icl = data_dir().join("icl_livingroom1");
        let options = BuildOptions {
            dataset: icl,
            format: None,
            read: ReadOptions { stride: 5, ..Default::default() },
            chunk_size: 10,
            chunking: zing3d_pipeline::Chunking::Fixed,
            frames_per_call: None,
            frame_select: zing3d_pipeline::FrameSelectConfig::default(),
            out_dir: out.clone(),
            resume: false,
            from: None,
            mapping: MappingConfig::default(),
            vlm: replay_vlm(),
            backend: None,
            write_viewer: true,
            cancel: None,
        };
        let mut events = Vec::new();
        let summary = zing3d_pipeline::build(&options, &mut |p| events.push(p)).unwrap();
        assert_eq!(events.first(), Some(&Progress::Start { total: 5, done: 0 }));
        assert_eq!(events.len(), 6);
        let graph =
            SceneGraph::from_json_str(&std::fs::read_to_string(&summary.graph_path).unwrap()).unwrap();
        LivingRoom { graph, summary, out }
    })
}

#[test]
fn living_room_matches_the_inventory_exactly() {
    let LivingRoom { graph, summary, .. } = living_room();
    assert_eq!((summary.chunks, summary.chunks_applied, summary.chunks_failed), (5, 5, 0));
    let icl = data_dir().join("icl_livingroom1");
    let inventory = Inventory::load(&icl.join("reference_2dsg/inventory.json")).unwrap();
    let report = evaluate_inventory(graph, &inventory);
    eprintln!("{report}");
    assert!(report.is_exact(), "{report}");
    assert_eq!(report.num_graph_objects, 5);
    assert_eq!(report.node_precision, 1.0);

    // Each merged centroid, projected into the frames where the reviewer boxed that object, falls inside
    // the box grown by 10% of the image size in at least 80% of them. Where the box is cut by the
    // image border, a centroid beyond that border (within the grown box across it) agrees too: the
    // centre of an object only partly in view may lie outside the image.
    let (width, height) = (640.0f64, 480.0f64);
    let chunks = load_reference_chunks(&icl.join("reference_2dsg")).unwrap();
    let dataset = zing3d_datasets::open(&icl, &ReadOptions { stride: 5, ..Default::default() }).unwrap();
    let cameras = zing3d_eval::cameras_from_dataset(&dataset);
    for a in centroid_box_agreement(graph, &inventory, &chunks, &cameras, 0.10) {
        eprintln!("{a}");
        let beyond_cut_border = |t: &zing3d_eval::BoxTest| {
            let (Some(b), Some([x, y])) = (t.box_px.as_ref(), t.centroid_px) else { return false };
            let (gx, gy) = (0.1 * width, 0.1 * height);
            let across_x = x >= b.x_min - gx && x <= b.x_max + gx;
            let across_y = y >= b.y_min - gy && y <= b.y_max + gy;
            (b.x_max >= width - 1.0 && x > width && across_y)
                || (b.x_min <= 1.0 && x < 0.0 && across_y)
                || (b.y_max >= height - 1.0 && y > height && across_x)
                || (b.y_min <= 1.0 && y < 0.0 && across_x)
        };
        let agree = a
            .tests
            .iter()
            .filter(|t| t.outcome == zing3d_eval::BoxTestOutcome::Hit || beyond_cut_border(t))
            .count();
        for t in a.tests.iter().filter(|t| t.outcome != zing3d_eval::BoxTestOutcome::Hit) {
            eprintln!("  miss{} {t:?}", if beyond_cut_border(t) { " (beyond the cut border)" } else { "" });
        }
        assert!(a.boxes_tested > 0, "{}: no box tested", a.gid);
        assert!(agree as f64 >= 0.8 * a.tests.len() as f64, "{a}: {agree} agree");
    }

    // The vase is on top of the cabinet by the geometric check.
    assert_eq!(relation_check(graph, &inventory, "G5", "on top of", "G3"), Some(CheckStatus::Consistent));

    // The run report records stage timings and the prompt version.
    let report: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&summary.report_path).unwrap()).unwrap();
    assert_eq!(report["prompt_version"], "chunk_2dsg.v2");
    let timings = &report["chunks"][0]["mapping"]["timings"];
    assert!(timings["grounding_s"].as_f64().unwrap() > 0.0 && timings["lifting_s"].as_f64().unwrap() > 0.0);
}

#[test]
fn living_room_map_takes_the_robot_near_the_tv() {
    let LivingRoom { graph, summary, out } = living_room();
    let yaml_path = summary.map_path.as_ref().expect("a floor was seen: map.yaml written");
    assert_eq!(graph.building().map.as_deref(), Some("map.yaml"), "graph.json names its map");
    let yaml = std::fs::read_to_string(yaml_path).unwrap();
    assert!(yaml.contains("resolution: 0.1") && yaml.contains("image: map.pgm"), "{yaml}");
    let map =
        zing3d_query::OccupancyMap::read(&yaml, std::fs::File::open(out.join("map.pgm")).unwrap()).unwrap();
    assert!(map.free_share() > 0.2, "free share {}", map.free_share());
    // From where the camera started, on the floor below it.
    let icl = data_dir().join("icl_livingroom1");
    let dataset = zing3d_datasets::open(&icl, &ReadOptions { stride: 5, ..Default::default() }).unwrap();
    let cam = dataset.poses()[0].translation.vector;
    let up = dataset.world_up();
    let pose = zing3d_geometry::nalgebra::Point3::from(
        cam - up.up().into_inner() * (up.height_of(&cam) - map.floor_m),
    );
    // map.yaml says where its frame is in this -Y-up world: a free cell, through the written
    // `zing3d_world_from_map`, is a world point on the floor inside that cell.
    let world_from_map: Vec<f64> = yaml
        .lines()
        .find_map(|l| l.strip_prefix("zing3d_world_from_map:"))
        .expect("map.yaml has zing3d_world_from_map")
        .trim()
        .trim_matches(['[', ']'])
        .split(',')
        .map(|v| v.trim().parse().unwrap())
        .collect();
    assert_eq!([world_from_map[2], world_from_map[6], world_from_map[10]], [0.0, -1.0, 0.0], "{yaml}");
    let free = map.cells.iter().position(|c| *c == zing3d_query::Cell::Free).expect("a free cell");
    let cell = (free % map.width, free / map.width);
    let centre_in_map = map.centre_in_map(cell);
    let centre_in_world =
        zing3d_geometry::nalgebra::Point3::from(zing3d_geometry::nalgebra::Vector3::from_fn(|r, _| {
            let m = &world_from_map[4 * r..4 * r + 4];
            m[0] * centre_in_map.x + m[1] * centre_in_map.y + m[2] * centre_in_map.z + m[3]
        }));
    assert_eq!(map.cell_of(&centre_in_world), Some(cell), "{centre_in_world:?}");
    assert!((up.height_of(&centre_in_world.coords) - map.floor_m).abs() < 1e-6, "{centre_in_world:?}");
    let r =
        zing3d_query::answer(graph, Some(&map), "go near the TV", Some(&pose), &Default::default()).unwrap();
    eprintln!("{}", r.summary());
    assert!(r.goal.label.to_lowercase().contains("tv"), "{:?}", r.goal);
    let t = r.target.expect("a target near the TV");
    assert!(t.distance_to_goal_m <= 1.0, "{t:?}");
    let length = r.path_length_m.expect("a path from the start");
    // docs/query.md quotes these figures (hardening issue, item 11: it said 0.9 m along 1.4 m).
    let docs = std::fs::read_to_string(PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../docs/query.md"))
        .unwrap();
    let quoted = format!("{:.2} m from the TV along a {length:.2} m path", t.distance_to_goal_m);
    assert!(docs.contains(&quoted), "docs/query.md does not say \"{quoted}\"");
    let tv = graph.object(zing3d_graph::ObjectId(r.goal.id)).unwrap();
    let straight = (tv.centroid() - pose).norm();
    assert!(
        length.is_finite() && length > 0.0 && length < straight + 6.0,
        "path {length} m, straight {straight}"
    );
    assert!(r.kept.len() <= 8);
}
