//! `zing3d demo`: the whole method offline in one command. Generates a synthetic multi-room scene,
//! builds its 3D scene graph with the simulated VLM, evaluates it against the exact truth and writes
//! the dataset, the graph, the reports and the viewer page.

use std::path::PathBuf;
use std::sync::Arc;

use anyhow::{Context, Result};
use clap::Args;
use zing3d_pipeline::BuildOptions;
use zing3d_synth::{SimProfile, SimVlm, SynthConfig};

/// Arguments of `zing3d demo` (all optional).
#[derive(Debug, Args)]
pub struct DemoArgs {
    /// Output folder.
    #[arg(long, default_value = "zing3d-demo")]
    pub out: PathBuf,
    /// Scene seed.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Rooms (on each storey).
    #[arg(long, default_value_t = 4)]
    pub rooms: usize,
    /// Storeys, 1 or 2; with 2 a staircase joins them.
    #[arg(long, default_value_t = 1, value_parser = crate::synth::parse_floors)]
    pub floors: usize,
    /// Door widths, metres: one width or a range MIN-MAX each door's is drawn from (0.6 to 1.2).
    #[arg(long, default_value = "0.9", value_parser = crate::synth::parse_door_widths)]
    pub door_widths: crate::synth::DoorWidths,
    /// Make one pair of rooms on each storey an open-plan space (see `zing3d synth --open-plan`).
    #[arg(long)]
    pub open_plan: bool,
    /// Frames [default: 150 per storey].
    #[arg(long)]
    pub frames: Option<usize>,
    /// Noise of the simulated VLM (1 = the default profile).
    #[arg(long, default_value_t = 1.0)]
    pub sim_noise: f64,
    /// Seed of the simulated VLM.
    #[arg(long, default_value_t = 0)]
    pub sim_seed: u64,
    /// Frames per chunk.
    #[arg(long, default_value_t = zing3d_pipeline::DEFAULT_CHUNK_SIZE)]
    pub chunk: usize,
    /// Where chunks are cut: `fixed` or `motion[:OVERLAP]` (see `zing3d build --chunking`).
    #[arg(long, default_value = "fixed", value_parser = zing3d_pipeline::Chunking::parse)]
    pub chunking: zing3d_pipeline::Chunking,
    /// How many of a chunk's frames the simulated VLM is sent (see `zing3d build --frames-per-call`).
    #[arg(long, value_parser = zing3d_pipeline::FramesPerCall::parse)]
    pub frames_per_call: Option<zing3d_pipeline::FramesPerCall>,
    /// Longest side of the images sent, pixels, or `full` (see `zing3d build --max-image-side`).
    #[arg(long, value_parser = zing3d_vlm::parse_image_side)]
    pub max_image_side: Option<u32>,
}

pub fn run(args: &DemoArgs) -> Result<()> {
    let started = std::time::Instant::now();
    let dataset = args.out.join("dataset");
    let cfg = SynthConfig {
        seed: args.seed,
        rooms: args.rooms,
        floors: args.floors,
        door_width_m: args.door_widths.0,
        open_plan: args.open_plan,
        frames: crate::synth::frames_for(args.frames, args.floors),
        ..SynthConfig::default()
    };
    let s = crate::synth::write(&cfg, &dataset)?;
    eprintln!(
        "scene: {}{}, {} ({} seen), {} frames at {}x{} -> {}",
        crate::counted(s.rooms, "room"),
        if cfg.floors > 1 { format!(" on {} storeys", cfg.floors) } else { String::new() },
        crate::counted(s.objects, "object"),
        s.objects_seen,
        s.frames,
        cfg.width,
        cfg.height,
        dataset.display()
    );
    let sim = Arc::new(SimVlm::open(&dataset, SimProfile::with_noise(args.sim_noise, args.sim_seed))?);
    let mut file = zing3d_vlm::VlmConfig::default();
    if let Some(px) = args.max_image_side {
        file.image.max_long_side_px = px;
    }
    let vlm = file.resolve_sim()?;
    let options = BuildOptions {
        chunk_size: args.chunk,
        chunking: args.chunking,
        frames_per_call: args.frames_per_call,
        backend: Some(Arc::clone(&sim) as Arc<dyn zing3d_vlm::VlmBackend>),
        ..BuildOptions::new(dataset.clone(), args.out.clone(), vlm)
    };
    let summary = crate::build::build_with_progress(&options)?;
    let sim_report = sim.report();
    let write = |name: &str, text: String| -> Result<PathBuf> {
        let path = args.out.join(name);
        zing3d_io::write_atomic(&path, text.as_bytes())
            .with_context(|| format!("cannot write {}", path.display()))?;
        Ok(path)
    };
    write(zing3d_synth::SIM_REPORT_FILE, serde_json::to_string_pretty(&sim_report)?)?;
    let graph_text = std::fs::read_to_string(&summary.graph_path)
        .with_context(|| format!("cannot read {}", summary.graph_path.display()))?;
    let graph = zing3d_graph::SceneGraph::from_json_str(&graph_text)?;
    let truth = zing3d_eval::SceneTruth::load(&dataset.join(zing3d_synth::TRUTH_FILE))?;
    let mut report = zing3d_eval::evaluate_truth(&graph, &truth, &zing3d_eval::TruthEvalConfig::default());
    report.sim_chunk_precision = Some(sim_report.chunk_precision);
    let metrics = write("metrics.json", serde_json::to_string_pretty(&report)?)?;
    println!("{report}");
    eprintln!(
        "{} ({} failed) in {:.1} s (total {:.1} s)",
        crate::built_line(&summary),
        summary.chunks_failed,
        summary.wall_time_s,
        started.elapsed().as_secs_f64()
    );
    eprintln!("dataset:  {}", dataset.display());
    eprintln!("graph:    {}", summary.graph_path.display());
    eprintln!("report:   {}", summary.report_path.display());
    eprintln!("metrics:  {}", metrics.display());
    if let Some(page) = &summary.viewer_path {
        eprintln!("viewer:   {} (open it in a browser)", page.display());
    }
    Ok(())
}
