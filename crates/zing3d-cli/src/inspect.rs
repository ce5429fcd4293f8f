//! `zing3d inspect`: a dataset at a glance.

use anyhow::{Context, Result};
use clap::Args;
use serde::Serialize;

use crate::args::DatasetArgs;

/// Arguments of `zing3d inspect`.
#[derive(Debug, Args)]
pub struct InspectArgs {
    #[command(flatten)]
    pub dataset: DatasetArgs,
    /// Print one JSON object instead of text.
    #[arg(long)]
    pub json: bool,
}

/// What `inspect --json` prints.
#[derive(Debug, Serialize)]
struct Report {
    format: String,
    path: String,
    frames: usize,
    width: u32,
    height: u32,
    fx: f64,
    fy: f64,
    cx: f64,
    cy: f64,
    color_width: u32,
    color_height: u32,
    first_frame: String,
    depth_min_m: f32,
    depth_max_m: f32,
    depth_valid_fraction: f64,
    path_length_m: f64,
    world_up: [f64; 3],
    has_instances: bool,
    warnings: Vec<String>,
}

pub fn run(args: &InspectArgs) -> Result<()> {
    let dataset = args.dataset.open()?;
    let first = dataset.load(0).context("cannot read the first frame")?;
    let k = dataset.intrinsics();
    let stats = first.depth.stats();
    let up = dataset.world_up().up();
    let report = Report {
        format: dataset.format().to_string(),
        path: dataset.root().display().to_string(),
        frames: dataset.len(),
        width: k.width,
        height: k.height,
        fx: k.fx,
        fy: k.fy,
        cx: k.cx,
        cy: k.cy,
        color_width: first.color.width(),
        color_height: first.color.height(),
        first_frame: first.name.clone(),
        depth_min_m: stats.min_m,
        depth_max_m: stats.max_m,
        depth_valid_fraction: stats.valid_fraction,
        path_length_m: dataset.path_length_m(),
        world_up: [up.x, up.y, up.z],
        has_instances: first.instances.is_some(),
        warnings: dataset
            .warnings()
            .iter()
            .cloned()
            .chain(dataset.skipped().map(|f| format!("skipped {f}")))
            .collect(),
    };
    if args.json {
        println!("{}", serde_json::to_string_pretty(&report)?);
        return Ok(());
    }
    println!("dataset      {}", report.path);
    println!("format       {}", report.format);
    println!("frames       {}", report.frames);
    println!("depth        {}x{} px", report.width, report.height);
    if (report.color_width, report.color_height) != (report.width, report.height) {
        println!("colour       {}x{} px", report.color_width, report.color_height);
    }
    println!(
        "intrinsics   fx {:.3}  fy {:.3}  cx {:.3}  cy {:.3}  (hfov {:.1} deg)",
        k.fx,
        k.fy,
        k.cx,
        k.cy,
        k.hfov_rad().to_degrees()
    );
    println!(
        "first frame  {}: depth {:.3}..{:.3} m, {:.1}% valid{}",
        report.first_frame,
        report.depth_min_m,
        report.depth_max_m,
        100.0 * report.depth_valid_fraction,
        if report.has_instances { ", instance ids" } else { "" }
    );
    println!("trajectory   {:.3} m", report.path_length_m);
    // `+ 0.0` turns -0 into 0, and a component that rounds to zero prints without its sign.
    let fixed = |v: f64| {
        let t = format!("{:.3}", v + 0.0);
        if t.trim_start_matches('-').chars().all(|c| c == '0' || c == '.') {
            t.trim_start_matches('-').to_owned()
        } else {
            t
        }
    };
    println!("world up     [{}, {}, {}]", fixed(up.x), fixed(up.y), fixed(up.z));
    for w in &report.warnings {
        println!("warning      {w}");
    }
    Ok(())
}
