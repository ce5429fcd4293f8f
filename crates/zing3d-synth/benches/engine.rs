//! Engine time per frame and per stage on a crowded scene: `Mapper::process_chunk` alone (frames decoded
//! and VLM answers parsed before the clock starts), with segment grounding (the default) and with box
//! plus depth grounding.
//!
//! 1. A crowded synthetic scene: 5 rooms, seed 1, 150 frames at 640x480, answered by the simulated VLM
//!    at default noise through the same runner and parser as a build (`--vlm sim`), in chunks of 10.
//! 2. The real 7-Scenes red kitchen with the hand-drawn boxes of
//!    `crates/zing3d-mapping/tests/data/redkitchen_boxes.json`, in the chunks that file covers (10 frames,
//!    every 5th source frame; the structure model first sees every 20th earlier frame, untimed, as a run
//!    would have). This scene holds only the fixture's few objects (one per chunk), so it checks the
//!    engine on real depth, not on a crowded scene.
//!
//! Per scene and grounding it prints the objects of the truth (the fixture's, for the kitchen), the
//! nodes built, the chunk objects per chunk, each stage's mean milliseconds per frame, their sum, the
//! wall time of `process_chunk` per frame (the stages do not time everything), and the median over
//! chunks of the engine's milliseconds per frame, computed as `run_report.json`'s
//! `engine_ms_per_frame_median` is. Every figure is the median of 3 repetitions of the whole run.
//!
//! `cargo bench -p zing3d-synth --bench engine` (about 25 s on 2 cores once built, 5 s of it rendering
//! the scene the first time; the scene is kept in the target's tmp folder, `engine-bench/`, and reused
//! while its settings are the same: delete that folder to render it again after a renderer change).

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::time::Instant;

use serde::Deserialize;
use zing3d_datasets::{Dataset, Frame, ReadOptions};
use zing3d_geometry::WorldUp;
use zing3d_graph::SceneGraph;
use zing3d_mapping::{GroundingKind, Mapper, MappingConfig, StageTimings};
use zing3d_synth::{SimProfile, SimVlm, SynthConfig, TRUTH_FILE, write_dataset};
use zing3d_vlm::{CATEGORIES, ChunkGraph, ChunkObject, ObjectView, PixelBox, VlmBackend, VlmRunner};

/// The crowded synthetic scene: 5 rooms, seed 1, 150 frames at 640x480 (the rest as the default).
fn synth_config() -> SynthConfig {
    SynthConfig { seed: 1, rooms: 5, frames: 150, width: 640, height: 480, ..SynthConfig::default() }
}
/// The simulated VLM's noise (1 = its documented default profile) and seed.
const SIM_NOISE: f64 = 1.0;
const SIM_SEED: u64 = 0;
/// Frames per chunk, as a build's default.
const CHUNK: usize = 10;
/// Red kitchen: every 5th source frame, as the fixture's tests read it.
const KITCHEN_STRIDE: usize = 5;
/// Red kitchen: the structure model sees every 20th source frame before a chunk (untimed).
const KITCHEN_WARMUP_STEP: usize = 20;
const GROUNDINGS: [GroundingKind; 2] = [GroundingKind::Segments, GroundingKind::BoxDepth];
const REPETITIONS: usize = 3;
/// Engine time per frame the median must stay under, milliseconds.
const TARGET_MS_PER_FRAME: f64 = 20.0;
/// The stages of [`StageTimings`], in the engine's order (the table's).
fn stage_names() -> [&'static str; 7] {
    StageTimings::default().named().map(|(n, _)| n)
}

/// One scene's input to the engine, everything decoded and parsed.
struct Workload {
    name: &'static str,
    up: WorldUp,
    /// Objects of the scene's truth (the fixture's objects for the kitchen).
    truth_objects: usize,
    chunks: Vec<Chunk>,
}

struct Chunk {
    graph: ChunkGraph,
    frames: Vec<Frame>,
    /// Frames the structure model sees before the chunk, untimed.
    warmup: Vec<Frame>,
}

/// One run of every chunk through a fresh mapper.
struct Run {
    /// Per stage, seconds summed over chunks ([`stage_names`] order).
    stage_s: [f64; 7],
    /// Wall time of `process_chunk`, summed over chunks, seconds.
    wall_s: f64,
    /// Per chunk: the engine's milliseconds per frame (`timings.total_s()` over the chunk's frames).
    chunk_ms_per_frame: Vec<f64>,
    nodes: usize,
    /// The rooms at the end: (name, floor area in m^2 when it has a region, objects in it).
    rooms: Vec<(String, Option<f64>, usize)>,
    doorways: usize,
}

fn stages(t: &StageTimings) -> [f64; 7] {
    t.named().map(|(_, s)| s)
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v.get(v.len() / 2).copied().unwrap_or(f64::NAN)
}

/// `run_report.json`'s `engine_ms_per_frame_median` (zing3d-pipeline `RunReport::new`): per applied
/// chunk `1000 * timings.total_s() / frames`, sorted, the element at `len / 2` (0 for no chunk).
fn engine_ms_per_frame_median(per_chunk: &[f64]) -> f64 {
    let mut v = per_chunk.to_vec();
    v.sort_by(f64::total_cmp);
    v.get(v.len() / 2).copied().unwrap_or(0.0)
}

fn run(w: &Workload, grounding: GroundingKind) -> Run {
    let config = MappingConfig { grounding, ..MappingConfig::default() };
    let graph = SceneGraph::new(config.graph_config(w.up)).expect("graph");
    let mut mapper = Mapper::new(graph, config).expect("mapper");
    let mut out = Run {
        stage_s: [0.0; 7],
        wall_s: 0.0,
        chunk_ms_per_frame: Vec::new(),
        nodes: 0,
        rooms: Vec::new(),
        doorways: 0,
    };
    for c in &w.chunks {
        if !c.warmup.is_empty() {
            mapper.observe_structure(&c.warmup);
        }
        let t = Instant::now();
        let report = mapper.process_chunk(&c.graph, &c.frames).expect("process_chunk");
        out.wall_s += t.elapsed().as_secs_f64();
        for (acc, s) in out.stage_s.iter_mut().zip(stages(&report.timings)) {
            *acc += s;
        }
        out.chunk_ms_per_frame.push(1000.0 * report.timings.total_s() / c.frames.len().max(1) as f64);
    }
    out.nodes = mapper.graph().num_objects();
    let g = mapper.graph();
    out.rooms = g
        .rooms()
        .map(|(id, r)| (r.name(), r.region.as_ref().map(|x| x.area_m2), g.room_objects(id).count()))
        .collect();
    out.doorways = g.doorways().count();
    out
}

/// The synthetic scene's folder: rendered once, reused while its `bench_config.json` matches
/// [`synth_config`].
fn synthetic_dataset() -> PathBuf {
    let cfg = synth_config();
    let dir = PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join("engine-bench").join(format!(
        "synth-seed{}-rooms{}-{}f-{}x{}",
        cfg.seed, cfg.rooms, cfg.frames, cfg.width, cfg.height
    ));
    let stamp = dir.join("bench_config.json");
    let wanted = serde_json::to_string(&cfg).expect("config json");
    if std::fs::read_to_string(&stamp).is_ok_and(|s| s == wanted) && dir.join(TRUTH_FILE).is_file() {
        println!("synthetic scene: reusing {}", dir.display());
        return dir;
    }
    let _ = std::fs::remove_dir_all(&dir);
    let s = write_dataset(&cfg, &dir, &mut |_, _| {}).expect("synth");
    std::fs::write(&stamp, wanted).expect("stamp");
    println!(
        "synthetic scene: {} rooms, {} objects ({} seen), {} frames rendered in {:.1} s into {}",
        s.rooms,
        s.objects,
        s.objects_seen,
        s.frames,
        s.render_s,
        dir.display()
    );
    dir
}

fn synthetic() -> Workload {
    let dir = synthetic_dataset();
    let truth = zing3d_eval::SceneTruth::load(&dir.join(TRUTH_FILE)).expect("truth");
    let dataset = zing3d_datasets::open(&dir, &ReadOptions::default()).expect("open the synthetic scene");
    let frames: Vec<Frame> = (0..dataset.len()).map(|i| dataset.load(i).expect("frame")).collect();
    let chunks: Vec<Vec<Frame>> = frames.chunks(CHUNK).map(<[Frame]>::to_vec).collect();
    // The answers go through the runner and parser a build uses with `--vlm sim` (retries included).
    let sim = Arc::new(SimVlm::open(&dir, SimProfile::with_noise(SIM_NOISE, SIM_SEED)).expect("sim"));
    let vlm = zing3d_vlm::VlmConfig::default().resolve_sim().expect("vlm config");
    let runner = VlmRunner::with_backend(sim as Arc<dyn VlmBackend>, &vlm).expect("runner");
    let requests = chunks.iter().enumerate().map(|(i, c)| zing3d_pipeline::chunk_request(i, c));
    let (outcomes, _) = runner.run_collect(requests);
    let mut answers: BTreeMap<usize, ChunkGraph> = BTreeMap::new();
    for o in outcomes {
        match o.result {
            Ok(g) => {
                answers.insert(o.chunk_index, g);
            }
            // A build skips such a chunk too (and leaves it out of the median).
            Err(f) => println!("synthetic scene: chunk {} failed, skipped: {}", o.chunk_index, f.reason),
        }
    }
    let chunks = chunks
        .into_iter()
        .enumerate()
        .filter_map(|(i, frames)| answers.remove(&i).map(|graph| Chunk { graph, frames, warmup: Vec::new() }))
        .collect();
    Workload {
        name: "synthetic, 5 rooms",
        up: dataset.world_up(),
        truth_objects: truth.objects.len(),
        chunks,
    }
}

#[derive(Deserialize)]
struct Fixture {
    objects: Vec<FixtureObject>,
}

#[derive(Deserialize)]
struct FixtureObject {
    label: String,
    category: String,
    views: Vec<FixtureView>,
}

#[derive(Deserialize)]
struct FixtureView {
    /// `frame-000750` and so on.
    frame: String,
    /// x0, y0, x1, y1 in colour pixels.
    loose_box: [f64; 4],
}

fn source_number(frame: &str) -> usize {
    frame.trim_start_matches("frame-").parse().unwrap_or_else(|_| panic!("fixture frame name {frame:?}"))
}

fn frame_named(d: &Dataset, name: &str) -> Frame {
    let i = d.entries().iter().position(|e| e.name == name).unwrap_or_else(|| panic!("no {name}"));
    d.load(i).unwrap_or_else(|e| panic!("{name}: {e}"))
}

/// The kitchen's chunks the fixture covers: those of a run with chunks of [`CHUNK`] frames, every
/// [`KITCHEN_STRIDE`]th source frame, that hold a fixture view; each with the fixture's objects.
fn kitchen() -> Workload {
    let path =
        Path::new(env!("CARGO_MANIFEST_DIR")).join("../zing3d-mapping/tests/data/redkitchen_boxes.json");
    let text = std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    let fixture: Fixture = serde_json::from_str(&text).expect("fixture json");
    let d = zing3d_datasets::open(&zing3d_testdata::dataset("7scenes_redkitchen"), &ReadOptions::default())
        .expect("open the red kitchen");
    let span = CHUNK * KITCHEN_STRIDE;
    // Chunk index -> the fixture's objects with views in it.
    let mut by_chunk: BTreeMap<usize, Vec<&FixtureObject>> = BTreeMap::new();
    for o in &fixture.objects {
        let mut chunks: Vec<usize> = o.views.iter().map(|v| source_number(&v.frame) / span).collect();
        chunks.dedup();
        assert_eq!(chunks.len(), 1, "{}: the fixture's views span chunks {chunks:?}", o.label);
        by_chunk.entry(chunks[0]).or_default().push(o);
    }
    let mut observed_up_to = 0;
    let chunks = by_chunk
        .into_iter()
        .map(|(ci, objects)| {
            let first = ci * span;
            let frames: Vec<Frame> = (0..CHUNK)
                .map(|k| frame_named(&d, &format!("frame-{:06}", first + KITCHEN_STRIDE * k)))
                .collect();
            let warmup = (observed_up_to..first)
                .step_by(KITCHEN_WARMUP_STEP)
                .map(|n| frame_named(&d, &format!("frame-{n:06}")))
                .collect();
            observed_up_to = first + span;
            let objects =
                objects.iter().enumerate().map(|(k, o)| chunk_object(k as u32 + 1, o, &frames)).collect();
            let graph = ChunkGraph {
                chunk_index: ci,
                frames: frames.iter().map(|f| f.name.clone()).collect(),
                room_type: "kitchen".into(),
                objects,
                relations: Vec::new(),
                warnings: Vec::new(),
            };
            Chunk { graph, frames, warmup }
        })
        .collect();
    Workload { name: "7-Scenes red kitchen", up: d.world_up(), truth_objects: fixture.objects.len(), chunks }
}

fn chunk_object(id: u32, o: &FixtureObject, frames: &[Frame]) -> ChunkObject {
    let category =
        if CATEGORIES.contains(&o.category.as_str()) { o.category.clone() } else { "other".into() };
    ChunkObject {
        id,
        label: o.label.clone(),
        description: String::new(),
        category,
        room_type: "kitchen".into(),
        views: o
            .views
            .iter()
            .map(|v| {
                let frame = frames
                    .iter()
                    .position(|f| f.name == v.frame)
                    .unwrap_or_else(|| panic!("{} is not in its chunk", v.frame));
                let [x_min, y_min, x_max, y_max] = v.loose_box;
                ObjectView {
                    frame,
                    box_2d: [0.0; 4],
                    box_px: PixelBox { x_min, y_min, x_max, y_max },
                    mask: None,
                }
            })
            .collect(),
    }
}

/// One row of the table: medians over the repetitions.
struct Row {
    scene: &'static str,
    grounding: GroundingKind,
    truth_objects: usize,
    nodes: usize,
    chunks: usize,
    chunk_objects_mean: f64,
    chunk_objects_max: usize,
    /// Per stage, mean milliseconds per frame.
    stage_ms: [f64; 7],
    wall_ms: f64,
    median_ms: f64,
    rooms: Vec<(String, Option<f64>, usize)>,
    doorways: usize,
}

fn measure(w: &Workload, grounding: GroundingKind) -> Row {
    let runs: Vec<Run> = (0..REPETITIONS).map(|_| run(w, grounding)).collect();
    let nodes = runs[0].nodes;
    assert!(runs.iter().all(|r| r.nodes == nodes), "{}: the engine is not deterministic", w.name);
    let frames: usize = w.chunks.iter().map(|c| c.frames.len()).sum();
    let per_frame_ms = |s: f64| 1000.0 * s / frames.max(1) as f64;
    let stage_ms = std::array::from_fn(|k| median(runs.iter().map(|r| per_frame_ms(r.stage_s[k])).collect()));
    let counts: Vec<usize> = w.chunks.iter().map(|c| c.graph.objects.len()).collect();
    Row {
        scene: w.name,
        grounding,
        truth_objects: w.truth_objects,
        nodes,
        chunks: w.chunks.len(),
        chunk_objects_mean: counts.iter().sum::<usize>() as f64 / counts.len().max(1) as f64,
        chunk_objects_max: counts.iter().copied().max().unwrap_or(0),
        stage_ms,
        wall_ms: median(runs.iter().map(|r| per_frame_ms(r.wall_s)).collect()),
        median_ms: median(runs.iter().map(|r| engine_ms_per_frame_median(&r.chunk_ms_per_frame)).collect()),
        rooms: runs[0].rooms.clone(),
        doorways: runs[0].doorways,
    }
}

fn print_table(rows: &[Row]) {
    println!(
        "\nms per frame, median of {REPETITIONS} runs; stages are means over the scene's frames, \"median\" is \
         `engine_ms_per_frame_median`, \"wall\" is `process_chunk`'s wall time\n"
    );
    let stage_heads: String = stage_names().iter().map(|s| format!(" {s} |")).collect();
    println!(
        "| scene | grounding | truth objects | nodes | chunks | chunk objects mean / max |{stage_heads} sum | wall | median |"
    );
    println!("|---|---|--:|--:|--:|--:|{}--:|--:|--:|", "--:|".repeat(stage_names().len()));
    for r in rows {
        let stages: String = r.stage_ms.iter().map(|ms| format!(" {ms:.2} |")).collect();
        println!(
            "| {} | {} | {} | {} | {} | {:.1} / {} |{stages} {:.2} | {:.2} | **{:.2}** |",
            r.scene,
            r.grounding.name(),
            r.truth_objects,
            r.nodes,
            r.chunks,
            r.chunk_objects_mean,
            r.chunk_objects_max,
            r.stage_ms.iter().sum::<f64>(),
            r.wall_ms,
            r.median_ms
        );
    }
}

fn main() {
    let started = Instant::now();
    let workloads = [synthetic(), kitchen()];
    println!("inputs ready in {:.1} s", started.elapsed().as_secs_f64());
    let mut rows = Vec::new();
    for w in &workloads {
        for grounding in GROUNDINGS {
            let t = Instant::now();
            rows.push(measure(w, grounding));
            println!(
                "{} / {}: {REPETITIONS} runs in {:.1} s",
                w.name,
                grounding.name(),
                t.elapsed().as_secs_f64()
            );
        }
    }
    print_table(&rows);
    println!("\nrooms at the end (segment grounding): name, floor area of its region, objects in it");
    for r in rows.iter().filter(|r| r.grounding == GroundingKind::Segments) {
        let rooms: Vec<String> = r
            .rooms
            .iter()
            .map(|(n, a, k)| {
                format!("{n} ({}, {k} objects)", a.map_or("no region".into(), |a| format!("{a:.1} m^2")))
            })
            .collect();
        println!("- {}: {} rooms, {} doorways: {}", r.scene, r.rooms.len(), r.doorways, rooms.join("; "));
    }
    println!();
    for w in &workloads {
        let r = rows
            .iter()
            .find(|r| r.scene == w.name && r.grounding == GroundingKind::Segments)
            .expect("segments row");
        println!(
            "{}: engine ms/frame median (segments): {:.2}, target <= {TARGET_MS_PER_FRAME} ({})",
            w.name,
            r.median_ms,
            if r.median_ms <= TARGET_MS_PER_FRAME { "met" } else { "NOT met" }
        );
    }
    println!("\ntotal {:.1} s", started.elapsed().as_secs_f64());
}
