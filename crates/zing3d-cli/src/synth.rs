//! `zing3d synth`: a synthetic multi-room scene with exact truth, written as a dataset.

use std::path::PathBuf;

use anyhow::{Result, bail};
use clap::Args;
use indicatif::{ProgressBar, ProgressStyle};
use zing3d_synth::{SimProfile, SynthConfig};

/// Arguments of `zing3d synth`.
#[derive(Debug, Args)]
pub struct SynthArgs {
    /// Seed: the same seed gives the same scene, frames and truth.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Rooms (2 to 8; on each storey).
    #[arg(long, default_value_t = 4)]
    pub rooms: usize,
    /// Storeys, 1 or 2; with 2 a staircase joins them.
    #[arg(long, default_value_t = 1, value_parser = parse_floors)]
    pub floors: usize,
    /// Door widths, metres: one width (0.9) or a range MIN-MAX (0.8-1.0) each door's width is drawn
    /// from (0.6 to 1.2).
    #[arg(long, default_value = "0.9", value_parser = parse_door_widths)]
    pub door_widths: DoorWidths,
    /// Make one pair of rooms on each storey an open-plan space (a living room open to the kitchen
    /// where they are side by side): the wall between them removed but for 0.3 m at each end.
    #[arg(long)]
    pub open_plan: bool,
    /// Frames along the trajectory [default: 150 per storey].
    #[arg(long)]
    pub frames: Option<usize>,
    /// Image size, WxH.
    #[arg(long, default_value = "640x480")]
    pub size: String,
    /// Horizontal field of view, degrees.
    #[arg(long, default_value_t = 70.0)]
    pub hfov: f64,
    /// Render depth without sensor noise.
    #[arg(long)]
    pub exact_depth: bool,
    /// Also write the simulated VLM's answers in the reviewer format (chunk_NN.json + inventory.json)
    /// into this folder, for `--vlm replay:<dir>` and `zing3d eval --inventory`.
    #[arg(long)]
    pub answers: Option<PathBuf>,
    /// Frames per chunk of those answers (at least 1).
    #[arg(long, default_value_t = 10, value_parser = clap::value_parser!(u64).range(1..))]
    pub chunk: u64,
    /// Noise of the simulated answers (1 = the default profile).
    #[arg(long, default_value_t = 1.0)]
    pub sim_noise: f64,
    /// Seed of the simulated answers.
    #[arg(long, default_value_t = 0)]
    pub sim_seed: u64,
    /// Render two visits of the house with K realistic changes between them (a chair pushed about
    /// a metre, a small object carried to another table, a lamp taken away, a box brought in, and
    /// round again), into OUT/visit1 and OUT/visit2, each a dataset with its own truth.json (the
    /// second lists the changes). One storey only.
    #[arg(long, value_name = "K")]
    pub revisit: Option<usize>,
    /// Output folder.
    #[arg(long)]
    pub out: PathBuf,
}

/// Parses `--floors`: 1 or 2.
pub fn parse_floors(text: &str) -> std::result::Result<usize, String> {
    match text.trim().parse::<usize>() {
        Ok(n @ 1..=2) => Ok(n),
        _ => Err(format!("storeys must be 1 or 2 (with 2 a staircase joins them), not {text:?}")),
    }
}

/// Door widths from the command line, metres: `[min, max]`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DoorWidths(pub [f64; 2]);

/// Parses `--door-widths`: `W` or `MIN-MAX`, metres, 0.6 to 1.2.
pub fn parse_door_widths(text: &str) -> std::result::Result<DoorWidths, String> {
    let bad =
        || format!("door widths: expected W or MIN-MAX in metres, 0.6 to 1.2 (e.g. 0.8-1.0), not {text:?}");
    let (a, b) = text.split_once('-').unwrap_or((text, text));
    let (a, b): (f64, f64) = (a.trim().parse().map_err(|_| bad())?, b.trim().parse().map_err(|_| bad())?);
    if !(a.is_finite() && b.is_finite() && (0.6..=1.2).contains(&a) && (a..=1.2).contains(&b)) {
        return Err(bad());
    }
    Ok(DoorWidths([a, b]))
}

/// The frame count: the one asked for, or [`zing3d_synth::FRAMES_PER_STOREY`] per storey.
pub fn frames_for(frames: Option<usize>, floors: usize) -> usize {
    frames.unwrap_or(zing3d_synth::FRAMES_PER_STOREY * floors)
}

/// Parses `WxH`.
pub fn parse_size(text: &str) -> Result<(u32, u32)> {
    let Some((w, h)) = text.split_once(['x', 'X']) else {
        bail!("--size {text:?}: expected WxH, e.g. 640x480")
    };
    match (w.trim().parse(), h.trim().parse()) {
        (Ok(w), Ok(h)) => Ok((w, h)),
        _ => bail!("--size {text:?}: expected WxH, e.g. 640x480"),
    }
}

/// A progress bar over `frames` frames, headed `what`.
fn render_bar(frames: usize, what: &str) -> ProgressBar {
    let bar = ProgressBar::new(frames as u64);
    bar.set_style(
        ProgressStyle::with_template(&format!(
            "{{spinner}} {what} [{{bar:40}}] {{pos}}/{{len}} frames eta {{eta}}"
        ))
        .unwrap_or_else(|_| ProgressStyle::default_bar())
        .progress_chars("=> "),
    );
    bar
}

/// Writes the dataset with a progress bar; returns the summary.
pub fn write(cfg: &SynthConfig, out: &std::path::Path) -> Result<zing3d_synth::SynthSummary> {
    let bar = render_bar(cfg.frames, "rendering");
    let summary = zing3d_synth::write_dataset(cfg, out, &mut |done, _| bar.set_position(done as u64))?;
    bar.finish_and_clear();
    Ok(summary)
}

pub fn run(args: &SynthArgs) -> Result<()> {
    let (width, height) = parse_size(&args.size)?;
    let cfg = SynthConfig {
        seed: args.seed,
        rooms: args.rooms,
        floors: args.floors,
        door_width_m: args.door_widths.0,
        open_plan: args.open_plan,
        frames: frames_for(args.frames, args.floors),
        width,
        height,
        hfov_deg: args.hfov,
        depth_noise: !args.exact_depth,
    };
    if let Some(k) = args.revisit {
        if args.answers.is_some() {
            bail!(
                "--answers is written for one visit; run `zing3d synth --answers` on OUT/visit1 or OUT/visit2 instead"
            );
        }
        return revisit(&cfg, k, &args.out);
    }
    let s = write(&cfg, &args.out)?;
    let storeys = if cfg.floors > 1 { format!(" on {} storeys", cfg.floors) } else { String::new() };
    eprintln!(
        "wrote {} of {}{storeys} with {} ({} seen) to {} in {:.1} s",
        crate::counted(s.frames, "frame"),
        crate::counted(s.rooms, "room"),
        crate::counted(s.objects, "object"),
        s.objects_seen,
        s.dir.display(),
        s.render_s
    );
    if let Some(dir) = &args.answers {
        zing3d_synth::write_reference_answers(
            &args.out,
            usize::try_from(args.chunk).unwrap_or(usize::MAX),
            SimProfile::with_noise(args.sim_noise, args.sim_seed),
            dir,
        )?;
        eprintln!("simulated answers: {}", dir.display());
    }
    Ok(())
}

/// Writes the two visits of `--revisit` with a progress bar and says what changed.
fn revisit(cfg: &SynthConfig, k: usize, out: &std::path::Path) -> Result<()> {
    let bar = render_bar(2 * cfg.frames, "rendering two visits");
    let s = zing3d_synth::write_revisit(cfg, k, out, &mut |done, _| bar.set_position(done as u64))?;
    bar.finish_and_clear();
    for v in [&s.first, &s.second] {
        eprintln!(
            "wrote {} of {} with {} ({} seen) to {} in {:.1} s",
            crate::counted(v.frames, "frame"),
            crate::counted(v.rooms, "room"),
            crate::counted(v.objects, "object"),
            v.objects_seen,
            v.dir.display(),
            v.render_s
        );
    }
    if s.changes.len() < k {
        eprintln!("warning: {} of the {k} changes asked for were made (no candidate left)", s.changes.len());
    }
    for c in &s.changes {
        let at = |p: Option<[f64; 3]>| {
            p.map_or(String::from("-"), |p| format!("({:.2}, {:.2}, {:.2})", p[0], p[1], p[2]))
        };
        let kind = serde_json::to_value(c.change)
            .ok()
            .and_then(|v| v.as_str().map(str::to_owned))
            .unwrap_or_default();
        eprintln!("  {kind:<8} #{} {}: {} -> {}", c.id, c.label, at(c.from), at(c.to));
    }
    Ok(())
}
