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
    let path = &args.dataset.path;
    let format = args.dataset.format().or_else(|| zing3d_datasets::detect(path));
    if format == Some(zing3d_datasets::DatasetFormat::Rosbag) {
        return bag(args);
    }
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

/// `inspect` of a ROS 2 bag: its topics with their roles, and what a build would choose from them.
fn bag(args: &InspectArgs) -> Result<()> {
    let path = &args.dataset.path;
    let report = zing3d_datasets::inspect_bag(path, &args.dataset.bag.options())
        .with_context(|| format!("cannot read bag {}", path.display()))?;
    if args.json {
        let mut value = serde_json::to_value(&report)?;
        if let Some(selection) = &report.selection {
            // The counts at the top level too, where a script looks first.
            value["unmatched_color"] = selection.unmatched_color.into();
            value["unmatched_depth"] = selection.unmatched_depth.into();
            value["no_pose"] = selection.no_pose.into();
        }
        println!("{}", serde_json::to_string_pretty(&value)?);
        return refused(&report);
    }
    println!("bag          {}", report.path.display());
    println!("format       {} ({} files, {} messages)", report.format, report.files.len(), report.messages);
    let width = report.topics.iter().map(|t| t.topic.len()).max().unwrap_or(5).max(5);
    println!("\n{:width$}  {:40}  {:>7}  {:>8}  role", "topic", "type", "count", "rate");
    for t in &report.topics {
        let rate = t.rate_hz.map_or("-".into(), |r| format!("{r:.1} Hz"));
        let role = t.role.map_or("-".into(), |r| {
            serde_json::to_value(r).map(|v| v.as_str().unwrap_or("").to_owned()).unwrap_or_default()
        });
        let detail = match (&t.encoding, t.width, t.height) {
            (Some(e), Some(w), Some(h)) => format!("  ({e}, {w}x{h})"),
            (Some(e), _, _) => format!("  ({e})"),
            (None, Some(w), Some(h)) => format!("  ({w}x{h})"),
            _ => String::new(),
        };
        println!("{:width$}  {:40}  {:>7}  {:>8}  {role}{detail}", t.topic, t.type_name, t.count, rate);
    }
    println!();
    match (&report.selection, &report.selection_error) {
        (Some(s), _) => {
            println!("colour       {}", s.color_topic);
            println!("depth        {}", s.depth_topic);
            println!(
                "camera info  {}{}",
                s.depth_info_topic,
                s.color_info_topic.as_ref().map(|c| format!(" (colour: {c})")).unwrap_or_default()
            );
            println!(
                "poses        {} -> {} through TF{}",
                s.world_frame,
                s.camera_frame,
                s.pose_topic.as_ref().map(|p| format!(" and {p}")).unwrap_or_default()
            );
            println!(
                "frames       {} over {:.1} s ({} colour and {} depth unmatched, {} without a pose)",
                report.frames, report.duration_s, s.unmatched_color, s.unmatched_depth, s.no_pose
            );
        }
        (None, Some(e)) => println!("frames       none: {e}"),
        (None, None) => {}
    }
    for w in &report.warnings {
        println!("warning      {w}");
    }
    refused(&report)
}

/// A bag that gives no frames is an error of `inspect` too (after its report), so that scripts can ask.
fn refused(report: &zing3d_datasets::BagInspection) -> Result<()> {
    match &report.selection_error {
        Some(e) => anyhow::bail!("{}: {e}", report.path.display()),
        None => Ok(()),
    }
}
