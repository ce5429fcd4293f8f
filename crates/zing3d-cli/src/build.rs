//! `zing3d build`: a dataset through a VLM into the 3D scene graph, with checkpoints and resume.

use std::path::PathBuf;
use std::sync::Arc;

use anyhow::{Context, Result};
use clap::Args;
use indicatif::{ProgressBar, ProgressStyle};
use zing3d_pipeline::{BuildOptions, Progress};
use zing3d_synth::SimProfile;

use crate::args::{DatasetArgs, EngineArgs, VlmArgs};

/// Arguments of `zing3d build`.
#[derive(Debug, Args)]
pub struct BuildArgs {
    #[command(flatten)]
    pub dataset: DatasetArgs,
    #[command(flatten)]
    pub vlm: VlmArgs,
    /// Frames per chunk sent to the VLM.
    #[arg(long, default_value_t = zing3d_pipeline::DEFAULT_CHUNK_SIZE)]
    pub chunk: usize,
    /// Where chunks are cut: `fixed` (every --chunk frames) or `motion[:OVERLAP]` (when the view overlaps
    /// the chunk's first by less than OVERLAP, default 0.5; --chunk frames at most).
    #[arg(long, default_value = "fixed", value_parser = zing3d_pipeline::Chunking::parse)]
    pub chunking: zing3d_pipeline::Chunking,
    /// How many of a chunk's frames the VLM is sent, chosen by the surface they cover, or `all`; the
    /// others still serve the engine.
    /// [default: the token curve's choice; every frame for a replay]
    #[arg(long, value_parser = zing3d_pipeline::FramesPerCall::parse)]
    pub frames_per_call: Option<zing3d_pipeline::FramesPerCall>,
    /// Output folder (graph.json, run_report.json, checkpoint.json).
    #[arg(long)]
    pub out: PathBuf,
    /// Continue an interrupted run from its checkpoint.
    #[arg(long)]
    pub resume: bool,
    /// Continue the graph of an earlier build (its graph.json, or its output folder) with this
    /// dataset as the next visit of the same scene, in the same world frame; with that build's
    /// checkpoint.json beside it, its engine state goes on too.
    #[arg(long, value_name = "GRAPH")]
    pub from: Option<PathBuf>,
    /// Exit 0 even when some chunks failed (their VLM call or answer), rather than 3; a run where no
    /// chunk could be applied still fails.
    #[arg(long)]
    pub allow_failed_chunks: bool,
    #[command(flatten)]
    pub engine: EngineArgs,
    /// Print the effective engine configuration and exit.
    #[arg(long)]
    pub print_config: bool,
    /// With `--vlm sim`: noise of the simulated answers (1 = the default profile, 0 = ideal).
    #[arg(long, default_value_t = 1.0)]
    pub sim_noise: f64,
    /// With `--vlm sim`: seed of the simulated answers.
    #[arg(long, default_value_t = 0)]
    pub sim_seed: u64,
    /// Do not write the viewer page (index.html) beside graph.json.
    #[arg(long)]
    pub no_viewer: bool,
    /// Record every association decision with the evidence that decided it (run_report.json) and
    /// write them in words to explain.txt.
    #[arg(long)]
    pub explain: bool,
}

/// The file `--explain` writes beside graph.json.
pub const EXPLAIN_FILE: &str = "explain.txt";

/// Writes the association decisions of a run report in words.
pub fn write_explanation(report_path: &std::path::Path, out: &std::path::Path) -> Result<()> {
    let text = std::fs::read_to_string(report_path)
        .with_context(|| format!("cannot read {}", report_path.display()))?;
    let report: zing3d_pipeline::RunReport =
        serde_json::from_str(&text).with_context(|| format!("bad run report {}", report_path.display()))?;
    let mut lines = String::new();
    for c in &report.chunks {
        let Some(m) = &c.mapping else { continue };
        if m.associations.is_empty() {
            continue;
        }
        lines += &format!(
            "== chunk {} ({} .. {})\n",
            c.chunk_index,
            c.frames.first().map_or("", |s| s),
            c.frames.last().map_or("", |s| s)
        );
        for r in &m.associations {
            lines += &r.describe();
        }
    }
    zing3d_io::write_atomic(out, lines.as_bytes()).with_context(|| format!("cannot write {}", out.display()))
}

pub fn run(args: &BuildArgs) -> Result<()> {
    let mapping = args.engine.mapping_config(args.explain)?;
    if args.print_config {
        let vlm = args.vlm.resolve()?;
        println!("# engine (--mapping-config)\n{}", mapping.to_toml_string());
        println!(
            "# VLM (--vlm-config; keys redacted)\n# backend = {:?}, model = {:?}, base URL = {:?}\n{}",
            vlm.backend,
            vlm.model,
            vlm.base_url,
            vlm.settings.to_toml_string()
        );
        return Ok(());
    }
    let vlm = args.vlm.resolve()?;
    let sim = match vlm.backend {
        zing3d_vlm::BackendKind::Sim => Some(Arc::new(
            zing3d_synth::SimVlm::open(
                &args.dataset.path,
                SimProfile::with_noise(args.sim_noise, args.sim_seed),
            )
            .context("--vlm sim")?,
        )),
        _ => None,
    };
    let options = BuildOptions {
        dataset: args.dataset.path.clone(),
        format: args.dataset.format(),
        read: args.dataset.read_options(),
        chunk_size: args.chunk,
        chunking: args.chunking,
        frames_per_call: args.frames_per_call,
        frame_select: zing3d_pipeline::FrameSelectConfig::default(),
        out_dir: args.out.clone(),
        resume: args.resume,
        from: args.from.clone(),
        mapping,
        vlm,
        backend: sim.clone().map(|s| s as Arc<dyn zing3d_vlm::VlmBackend>),
        write_viewer: !args.no_viewer,
        cancel: None,
    };
    let summary = build_with_progress(&options)?;
    if let Some(sim) = sim {
        let path = args.out.join(zing3d_synth::SIM_REPORT_FILE);
        zing3d_io::write_atomic(&path, serde_json::to_string_pretty(&sim.report())?.as_bytes())
            .with_context(|| format!("cannot write {}", path.display()))?;
    }
    eprintln!(
        "{} ({} applied, {} failed) in {:.1} s",
        crate::built_line(&summary),
        summary.chunks_applied,
        summary.chunks_failed,
        summary.wall_time_s
    );
    eprintln!("graph: {}\nreport: {}", summary.graph_path.display(), summary.report_path.display());
    if let Some(page) = &summary.viewer_path {
        eprintln!("viewer: {}", page.display());
    }
    if let Some(map) = &summary.map_path {
        eprintln!("map: {} (ROS map_server; `zing3d query` reads it)", map.display());
    } else if let Some(why) = &summary.no_map {
        eprintln!("map: none: {why}");
    }
    if args.explain {
        let path = args.out.join(EXPLAIN_FILE);
        write_explanation(&summary.report_path, &path)?;
        eprintln!("explain: {}", path.display());
    }
    outcome(&summary, args.allow_failed_chunks)
}

/// The exit of a finished build: an error when no chunk could be applied, exit code 3 when some failed
/// (unless they are allowed), success otherwise.
fn outcome(summary: &zing3d_pipeline::BuildSummary, allow_failed_chunks: bool) -> Result<()> {
    let reasons = || {
        let mut text = summary.failures.iter().take(5).map(|f| format!("\n  {f}")).collect::<String>();
        if summary.failures.len() > 5 {
            text += &format!("\n  ... and {} more (run_report.json)", summary.failures.len() - 5);
        }
        text
    };
    if summary.chunks > 0 && summary.chunks_done == 0 {
        return Err(crate::Exit {
            code: crate::EXIT_ERROR,
            message: format!(
                "error: no chunk could be applied ({} of {} failed); the graph is empty:{}",
                summary.chunks_failed,
                summary.chunks,
                reasons()
            ),
        }
        .into());
    }
    if summary.chunks_failed > 0 && !allow_failed_chunks {
        return Err(crate::Exit {
            code: crate::EXIT_CHUNKS_FAILED,
            message: format!(
                "warning: {} of {} chunks failed; the graph holds the others. `--resume` tries the failed \
                 ones again; `--allow-failed-chunks` makes this exit 0:{}",
                summary.chunks_failed,
                summary.chunks,
                reasons()
            ),
        }
        .into());
    }
    Ok(())
}

/// Runs a build with a progress bar on stderr.
pub fn build_with_progress(options: &BuildOptions) -> Result<zing3d_pipeline::BuildSummary> {
    let bar = ProgressBar::hidden();
    let mut on_progress = |p: Progress| match p {
        Progress::Start { total, done } => {
            bar.set_draw_target(indicatif::ProgressDrawTarget::stderr());
            bar.set_length(total as u64);
            bar.set_position(done as u64);
            bar.set_style(
                ProgressStyle::with_template(
                    "{spinner} building [{bar:40}] {pos}/{len} chunks {msg} eta {eta}",
                )
                .unwrap_or_else(|_| ProgressStyle::default_bar())
                .progress_chars("=> "),
            );
        }
        Progress::Chunk { objects, failed, .. } => {
            bar.set_message(format!("{objects} objects{}", if failed { " (a chunk failed)" } else { "" }));
            bar.inc(1);
        }
    };
    let summary = zing3d_pipeline::build(options, &mut on_progress)?;
    bar.finish_and_clear();
    Ok(summary)
}
