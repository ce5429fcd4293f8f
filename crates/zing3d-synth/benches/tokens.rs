//! VLM tokens per scene against graph quality: 5 synthetic scenes (seeds 1-5, 4 rooms, 150 frames at
//! 640x480, default noise) built with the simulated VLM for the first requests (prompt v1, every frame
//! of a chunk, 1024 px) and for a sweep of the compact prompt (v2) with frame budgets and image sides.
//! Prints, per setting, the mean per scene of image, text and output tokens (image tokens by Gemini 2.x's
//! rule, which the run reports, and by Qwen2.5-VL's patch rule for comparison), node precision, recall,
//! duplicates and centroid error, marks the Pareto front (fewest input tokens for the quality), and
//! writes the table as CSV for `scripts/plot_tokens.py`.
//!
//! `cargo bench -p zing3d-synth --bench tokens` (about 12 minutes on 2 cores; `-- --only "v2 frames 4 side 448|..."`
//! runs the first setting and those named; `-- --sim-seeds K` answers each scene with K simulator seeds); the CSV goes to `$ZING3D_TOKENS_CSV` (default
//! `target/tokens_curve.csv`).

use std::sync::Arc;

use zing3d_eval::{TruthEvalConfig, TruthReport, evaluate_truth};
use zing3d_pipeline::{BuildOptions, FramesPerCall};
use zing3d_synth::{SimProfile, SimVlm, SynthConfig, TRUTH_FILE, write_dataset};
use zing3d_vlm::{ImageTokenRule, QWEN25_MAX_PIXELS, QWEN25_MIN_PIXELS, sent_size};

const SEEDS: [u64; 5] = [1, 2, 3, 4, 5];

/// One request setting of the sweep.
#[derive(Debug, Clone, Copy)]
struct Setting {
    prompt: &'static str,
    /// Frames per chunk (the most, by motion).
    chunk: usize,
    /// Chunks cut by motion (view overlap under a half) rather than every `chunk` frames.
    motion: bool,
    frames: FramesPerCall,
    /// Longest image side sent (0: as rendered).
    side: u32,
}

impl Setting {
    fn name(&self) -> String {
        let side = if self.side == 0 { "full".to_string() } else { self.side.to_string() };
        let chunk = match (self.motion, self.chunk) {
            (true, n) => format!("motion {n} "),
            (false, 10) => String::new(),
            (false, n) => format!("chunk {n} "),
        };
        format!("{} {chunk}frames {} side {side}", self.prompt, self.frames.key())
    }
}

fn settings() -> Vec<Setting> {
    let s = |prompt, chunk, frames, side| Setting { prompt, chunk, motion: false, frames, side };
    let mut out = vec![
        s("v1", 10, FramesPerCall::All, 1024),
        s("v2", 10, FramesPerCall::All, 1024),
        s("v2", 10, FramesPerCall::All, 448),
        // Between 448 and 320: where a model paying per 28 px patch (Qwen2.5-VL) halves its tokens.
        s("v2", 10, FramesPerCall::All, 416),
        s("v2", 10, FramesPerCall::All, 384),
        s("v2", 10, FramesPerCall::All, 320),
    ];
    for k in [6, 5, 4, 3] {
        for side in [1024, 448, 320] {
            out.push(s("v2", 10, FramesPerCall::Budget(k), side));
        }
    }
    // Longer chunks with a budget: fewer calls (less prompt text), each seeing more of the scene.
    out.push(s("v2", 15, FramesPerCall::Budget(9), 1024));
    out.push(s("v2", 15, FramesPerCall::Budget(8), 1024));
    out.push(s("v2", 20, FramesPerCall::Budget(10), 1024));
    out.push(s("v2", 20, FramesPerCall::Budget(8), 1024));
    out.push(s("v2", 30, FramesPerCall::Budget(10), 1024));
    // Chunks cut where the view moves on (the synthetic trajectory moves on within a few frames).
    out.push(Setting { motion: true, ..s("v2", 30, FramesPerCall::All, 1024) });
    out
}

/// Means over the seeds of one setting.
#[derive(Debug, Clone, Default)]
struct Row {
    name: String,
    images: f64,
    image_tokens: f64,
    image_tokens_qwen: f64,
    text_tokens: f64,
    output_tokens: f64,
    precision: f64,
    recall: f64,
    duplicates: f64,
    centroid_cm: f64,
}

impl Row {
    fn input(&self) -> f64 {
        self.image_tokens + self.text_tokens
    }
}

fn build(
    dataset: &std::path::Path,
    out: &std::path::Path,
    s: Setting,
    sim_seed: u64,
) -> (TruthReport, zing3d_vlm::UsageTotals) {
    let sim = Arc::new(SimVlm::open(dataset, SimProfile::with_noise(1.0, sim_seed)).expect("sim"));
    let mut file = zing3d_vlm::VlmConfig { chunk_prompt: s.prompt.into(), ..Default::default() };
    file.image.max_long_side_px = s.side;
    let vlm = file.resolve_sim().expect("config");
    let options = BuildOptions {
        backend: Some(Arc::clone(&sim) as Arc<dyn zing3d_vlm::VlmBackend>),
        write_viewer: false,
        chunk_size: s.chunk,
        chunking: if s.motion {
            zing3d_pipeline::Chunking::Motion { min_overlap: zing3d_pipeline::Chunking::DEFAULT_MIN_OVERLAP }
        } else {
            zing3d_pipeline::Chunking::Fixed
        },
        frames_per_call: Some(s.frames),
        ..BuildOptions::new(dataset.to_path_buf(), out.to_path_buf(), vlm)
    };
    let summary = zing3d_pipeline::build(&options, &mut |_| {}).expect("build");
    let graph = zing3d_graph::SceneGraph::from_json_str(
        &std::fs::read_to_string(&summary.graph_path).expect("graph"),
    )
    .expect("graph json");
    let truth = zing3d_eval::SceneTruth::load(&dataset.join(TRUTH_FILE)).expect("truth");
    let report = evaluate_truth(&graph, &truth, &TruthEvalConfig::default());
    let run: zing3d_pipeline::RunReport =
        serde_json::from_str(&std::fs::read_to_string(&summary.report_path).expect("report"))
            .expect("report json");
    (report, run.vlm.totals)
}

/// Adds one build to a setting's sums.
fn add(
    row: &mut Row,
    r: &TruthReport,
    t: &zing3d_vlm::UsageTotals,
    cfg: &SynthConfig,
    s: &Setting,
    qwen: &ImageTokenRule,
) {
    let (w, h) = sent_size(cfg.width, cfg.height, s.side);
    row.images += t.images as f64;
    row.image_tokens += t.input_image_tokens as f64;
    row.image_tokens_qwen += t.images as f64 * qwen.tokens(w, h) as f64;
    row.text_tokens += t.input_text_tokens as f64;
    row.output_tokens += t.output_tokens as f64;
    row.precision += r.node_precision.unwrap_or(0.0);
    row.recall += r.recall.unwrap_or(0.0);
    row.duplicates += r.duplicates as f64;
    row.centroid_cm += 100.0 * r.centroid_error_median_m.unwrap_or(0.0);
}

fn main() {
    let root = tempfile::tempdir().expect("tempdir");
    // `-- --only "NAME|NAME"`: the first setting and those named (a quick look at a few).
    let args: Vec<String> = std::env::args().collect();
    let only = args.iter().position(|a| a == "--only").and_then(|i| args.get(i + 1)).cloned();
    // `-- --sim-seeds K`: each scene answered by K simulator seeds (0..K), to average out its draws.
    let sim_seeds: u64 = args
        .iter()
        .position(|a| a == "--sim-seeds")
        .and_then(|i| args.get(i + 1))
        .and_then(|k| k.parse().ok())
        .unwrap_or(1)
        .max(1);
    let settings: Vec<Setting> = settings()
        .into_iter()
        .enumerate()
        .filter(|(i, s)| *i == 0 || only.as_ref().is_none_or(|o| o.split('|').any(|p| s.name() == p)))
        .map(|(_, s)| s)
        .collect();
    let mut sums: Vec<Row> = settings.iter().map(|s| Row { name: s.name(), ..Row::default() }).collect();
    let qwen = ImageTokenRule::QwenPatches { min_pixels: QWEN25_MIN_PIXELS, max_pixels: QWEN25_MAX_PIXELS };
    for seed in SEEDS {
        let dataset = root.path().join(format!("scene{seed}"));
        let cfg = SynthConfig { seed, ..SynthConfig::default() };
        write_dataset(&cfg, &dataset, &mut |_, _| {}).expect("synth");
        for (i, s) in settings.iter().enumerate() {
            for sim_seed in 0..sim_seeds {
                let out = root.path().join(format!("out{seed}-{i}-{sim_seed}"));
                let (r, t) = build(&dataset, &out, *s, sim_seed);
                add(&mut sums[i], &r, &t, &cfg, s, &qwen);
                eprintln!(
                    "seed {seed}/{sim_seed} {:<34} input {:>6} output {:>6} precision {:.3} recall {:.3} duplicates {}",
                    s.name(),
                    t.input_tokens,
                    t.output_tokens,
                    r.node_precision.unwrap_or(0.0),
                    r.recall.unwrap_or(0.0),
                    r.duplicates
                );
            }
        }
    }
    let n = (SEEDS.len() as u64 * sim_seeds) as f64;
    let rows: Vec<Row> = sums
        .into_iter()
        .map(|r| Row {
            images: r.images / n,
            image_tokens: r.image_tokens / n,
            image_tokens_qwen: r.image_tokens_qwen / n,
            text_tokens: r.text_tokens / n,
            output_tokens: r.output_tokens / n,
            precision: r.precision / n,
            recall: r.recall / n,
            duplicates: r.duplicates / n,
            centroid_cm: r.centroid_cm / n,
            name: r.name,
        })
        .collect();
    // On the front when no other setting has fewer input tokens with precision and recall as high.
    let front: Vec<bool> = rows
        .iter()
        .map(|a| {
            !rows.iter().any(|b| {
                b.input() < a.input() && b.precision >= a.precision - 1e-9 && b.recall >= a.recall - 1e-9
            })
        })
        .collect();
    let base = &rows[0];
    println!(
        "\nmeans per scene over seeds {SEEDS:?} x {sim_seeds} simulator seeds (default noise); input = image \
         (Gemini 2.x rule) + text; x = input tokens of the first requests over these"
    );
    println!(
        "| setting | images | image tok | image tok (Qwen) | text tok | input tok | x fewer | output tok | node prec. | recall | duplicates | centroid (cm) | front |"
    );
    println!("| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |");
    let mut csv = String::from(
        "setting,images,image_tokens,image_tokens_qwen,text_tokens,input_tokens,output_tokens,precision,recall,duplicates,centroid_cm,front\n",
    );
    for (r, f) in rows.iter().zip(&front) {
        println!(
            "| {} | {:.0} | {:.0} | {:.0} | {:.0} | {:.0} | {:.2} | {:.0} | {:.3} | {:.3} | {:.1} | {:.1} | {} |",
            r.name,
            r.images,
            r.image_tokens,
            r.image_tokens_qwen,
            r.text_tokens,
            r.input(),
            base.input() / r.input(),
            r.output_tokens,
            r.precision,
            r.recall,
            r.duplicates,
            r.centroid_cm,
            if *f { "yes" } else { "" }
        );
        csv += &format!(
            "{},{:.1},{:.1},{:.1},{:.1},{:.1},{:.1},{:.4},{:.4},{:.2},{:.2},{}\n",
            r.name,
            r.images,
            r.image_tokens,
            r.image_tokens_qwen,
            r.text_tokens,
            r.input(),
            r.output_tokens,
            r.precision,
            r.recall,
            r.duplicates,
            r.centroid_cm,
            f
        );
    }
    let path = std::env::var("ZING3D_TOKENS_CSV").unwrap_or_else(|_| {
        concat!(env!("CARGO_MANIFEST_DIR"), "/../../target/tokens_curve.csv").to_string()
    });
    // The folder may not exist yet (a build with another CARGO_TARGET_DIR).
    if let Some(parent) = std::path::Path::new(&path).parent() {
        let _ = std::fs::create_dir_all(parent);
    }
    match std::fs::write(&path, csv) {
        Ok(()) => println!("\nCSV: {path}"),
        Err(e) => eprintln!("cannot write {path}: {e}"),
    }
}
