//! Engine benchmarks. Run: `cargo bench -p zing3d-pipeline --bench engine` (the engine is
//! zing3d-mapping's; the bench lives here because it replays answers through the VLM layer).
//!
//! 1. Engine time per frame (grounding + lifting + merging + relations + rooms; frames decoded before,
//!    VLM answers replayed) over the ICL-NUIM living room, every 5th frame, chunks of 10.
//! 2. Scale: one real chunk merged into a graph that already holds N synthetic objects (N = 50 and 5,000,
//!    at the same density), which must cost at most 1.2x more at 5,000 (the spatial index at work).

use std::sync::Arc;
use std::time::Instant;

use zing3d_datasets::{Frame, ReadOptions};
use zing3d_geometry::nalgebra::Point3;
use zing3d_geometry::{PointCloud, WorldUp};
use zing3d_graph::{GraphConfig, ObjectNode, SceneGraph};
use zing3d_mapping::{Mapper, MappingConfig};
use zing3d_vlm::{ChunkGraph, VlmBackend};

const STRIDE: usize = 5;
const CHUNK: usize = 10;
const REPETITIONS: usize = 5;
const SCALES: [usize; 2] = [50, 5_000];
/// Synthetic objects sit on a grid with this spacing, metres (same density at every scale).
const GRID_SPACING_M: f64 = 1.5;
const LABELS: [&str; 6] = ["chair", "table", "lamp", "plant", "bookshelf", "box"];

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

fn living_room() -> (Vec<Vec<Frame>>, Vec<ChunkGraph>, WorldUp) {
    let root = zing3d_testdata::dataset("icl_livingroom1");
    let dataset = zing3d_datasets::open(&root, &ReadOptions { stride: STRIDE, ..Default::default() })
        .unwrap_or_else(|e| panic!("cannot open {}: {e}", root.display()));
    let frames: Vec<Frame> = (0..dataset.len()).map(|i| dataset.load(i).expect("frame")).collect();
    let chunks: Vec<Vec<Frame>> = frames.chunks(CHUNK).map(<[Frame]>::to_vec).collect();
    let backend: Arc<dyn VlmBackend> = Arc::new(
        zing3d_vlm::ReplayBackend::new(
            &root.join("reference_2dsg"),
            zing3d_vlm::BoxConvention::GeminiYxyx1000,
        )
        .expect("replay"),
    );
    let runner = zing3d_vlm::VlmRunner::new(backend, zing3d_vlm::RunOptions::default()).expect("runner");
    let requests = chunks.iter().enumerate().map(|(i, c)| zing3d_pipeline::chunk_request(i, c));
    let (outcomes, _) = runner.run_collect(requests);
    let graphs = outcomes.into_iter().map(|o| o.result.expect("replayed chunk")).collect();
    (chunks, graphs, dataset.world_up())
}

fn new_mapper(up: WorldUp) -> Mapper {
    let mapping = MappingConfig::default();
    Mapper::new(SceneGraph::new(mapping.graph_config(up)).expect("graph"), mapping).expect("mapper")
}

/// A graph with `n` small synthetic objects on a grid around (and away from) the living room.
fn synthetic_graph(n: usize, up: WorldUp) -> SceneGraph {
    let mut g = SceneGraph::new(GraphConfig { world_up: up, ..GraphConfig::default() }).expect("graph");
    let side = (n as f64).sqrt().ceil() as usize;
    for i in 0..n {
        let (gx, gz) = ((i % side) as f64, (i / side) as f64);
        // Offset so the grid starts 3 m beside the living room's objects.
        let (cx, cz) = (5.0 + gx * GRID_SPACING_M, -3.0 + gz * GRID_SPACING_M);
        let mut pts = Vec::new();
        for a in 0..8 {
            for b in 0..8 {
                for c in 0..4 {
                    pts.push(Point3::new(
                        (cx + f64::from(a) * 0.04) as f32,
                        (f64::from(c) * 0.04 - 0.5) as f32,
                        (cz + f64::from(b) * 0.04) as f32,
                    ));
                }
            }
        }
        let node = ObjectNode::from_cloud(LABELS[i % LABELS.len()], PointCloud::from_points(pts), up)
            .expect("object")
            .with_source(1_000_000 + i as u32, 1);
        g.insert_object(node);
    }
    g
}

fn main() {
    let (chunks, graphs, up) = living_room();
    let frames: usize = chunks.iter().map(Vec::len).sum();
    println!("living room: {frames} frames in {} chunks of {CHUNK} (every {STRIDE}th frame)", chunks.len());

    // 1. Per-frame engine time.
    let mut per_frame_ms = Vec::new();
    let mut stage = [0.0f64; 7];
    let mut names = [""; 7];
    for _ in 0..REPETITIONS {
        let mut mapper = new_mapper(up);
        for (g, f) in graphs.iter().zip(&chunks) {
            let t = Instant::now();
            let r = mapper.process_chunk(g, f).expect("chunk");
            per_frame_ms.push(1000.0 * t.elapsed().as_secs_f64() / f.len() as f64);
            for ((acc, name), (n, v)) in stage.iter_mut().zip(names.iter_mut()).zip(r.timings.named()) {
                *acc += v;
                *name = n;
            }
        }
        assert_eq!(mapper.graph().num_objects(), 5, "the replay must build the 5 objects");
    }
    let total: f64 = stage.iter().sum();
    println!(
        "engine time per frame: median {:.2} ms (target < 10 ms), max {:.2} ms",
        median(per_frame_ms.clone()),
        per_frame_ms.iter().copied().fold(0.0, f64::max)
    );
    let shares: Vec<String> =
        names.iter().zip(stage).map(|(n, s)| format!("{n} {:.0}%", 100.0 * s / total)).collect();
    println!("  stage shares: {}", shares.join(", "));

    // 2. Scale: chunk 1 (five objects) merged into a graph holding N synthetic objects.
    let mut times = Vec::new();
    for &n in &SCALES {
        let base = synthetic_graph(n, up);
        let mut secs = Vec::new();
        for _ in 0..REPETITIONS * 2 {
            let mut mapper = Mapper::new(base.clone(), MappingConfig::default()).expect("mapper");
            let t = Instant::now();
            mapper.process_chunk(&graphs[1], &chunks[1]).expect("chunk");
            secs.push(t.elapsed().as_secs_f64());
            assert_eq!(mapper.graph().num_objects(), n + 5);
        }
        let m = median(secs);
        println!("merge one chunk into {n:>5} objects: {:.2} ms", 1000.0 * m);
        times.push(m);
    }
    println!("ratio {} / {} objects: {:.2} (target <= 1.2)", SCALES[1], SCALES[0], times[1] / times[0]);
}
