//! `zing3d export`: a built `graph.json` to GraphML, node-link JSON, DOT, PLY, or ROS 2 markers in MCAP.

use std::path::PathBuf;

use anyhow::{Context, Result};
use clap::{Args, ValueEnum};
use zing3d_graph::{ExportOptions, PlyColorMode, PlyOptions, SceneGraph};

/// `--to`: the export formats.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum ExportFormat {
    /// GraphML, for networkx, yEd and Gephi.
    Graphml,
    /// networkx node-link JSON.
    #[value(alias = "json")]
    NodeLink,
    /// Graphviz DOT.
    Dot,
    /// PLY: the objects' clouds and boxes.
    Ply,
    /// MCAP of ROS 2 visualization_msgs/MarkerArray (boxes, labels, relations, rooms, a query's path)
    /// and the graph as JSON, for Foxglove and RViz.
    Mcap,
}

impl ExportFormat {
    /// The graph crate's format (the one switch over the writers); `None` for the markers.
    fn format(self) -> Option<zing3d_graph::ExportFormat> {
        Some(match self {
            Self::Graphml => zing3d_graph::ExportFormat::Graphml,
            Self::NodeLink => zing3d_graph::ExportFormat::NodeLink,
            Self::Dot => zing3d_graph::ExportFormat::Dot,
            Self::Ply => zing3d_graph::ExportFormat::Ply,
            Self::Mcap => return None,
        })
    }
}

/// Arguments of `zing3d export`.
#[derive(Debug, Args)]
pub struct ExportArgs {
    /// A `graph.json` written by `zing3d build`.
    pub graph: PathBuf,
    /// The format to write.
    #[arg(long, value_enum)]
    pub to: ExportFormat,
    /// Output file.
    #[arg(long)]
    pub out: PathBuf,
    /// Keep relations whose geometric check contradicted them.
    #[arg(long)]
    pub include_contradicted: bool,
    /// PLY: colour points with their own colours instead of one colour per object.
    #[arg(long)]
    pub original_colors: bool,
    /// MCAP: the TF frame the graph's coordinates are in (default: the world frame of the bag the graph
    /// was built from, as run_report.json beside it says, else map).
    #[arg(long)]
    pub frame_id: Option<String>,
    /// MCAP: the markers' stamp, seconds on the bag's clock (0: the clock's start).
    #[arg(long, default_value_t = 0.0)]
    pub stamp: f64,
    /// MCAP: a query result (`zing3d query --json` output) whose path and goal are drawn.
    #[arg(long)]
    pub query_result: Option<PathBuf>,
}

pub fn run(args: &ExportArgs) -> Result<()> {
    let text = std::fs::read_to_string(&args.graph)
        .with_context(|| format!("cannot read {}", args.graph.display()))?;
    let graph = SceneGraph::from_json_str(&text)
        .with_context(|| format!("{} is not a zing3d graph", args.graph.display()))?;
    let mut bytes = Vec::new();
    match args.to.format() {
        Some(format) => {
            let options = ExportOptions { include_contradicted: args.include_contradicted };
            let color_mode =
                if args.original_colors { PlyColorMode::Original } else { PlyColorMode::PerObject };
            graph.export(
                format,
                &mut bytes,
                &options,
                &PlyOptions { color_mode, ..PlyOptions::default() },
            )?;
        }
        None => bytes = markers(args, &text)?,
    }
    zing3d_io::write_atomic(&args.out, &bytes)
        .with_context(|| format!("cannot write {}", args.out.display()))?;
    let relations =
        if args.include_contradicted { graph.num_relations() } else { graph.num_live_relations() };
    eprintln!(
        "{}, {}, {} written to {}",
        crate::counted(graph.num_objects(), "object"),
        crate::counted(graph.num_rooms(), "room"),
        crate::counted(relations, "relation"),
        args.out.display()
    );
    Ok(())
}

/// The MCAP of markers.
fn markers(args: &ExportArgs, graph_json: &str) -> Result<Vec<u8>> {
    let query = match &args.query_result {
        Some(path) => {
            let text =
                std::fs::read_to_string(path).with_context(|| format!("cannot read {}", path.display()))?;
            Some(serde_json::from_str(&text).with_context(|| format!("{} is not JSON", path.display()))?)
        }
        None => None,
    };
    anyhow::ensure!(
        args.stamp.is_finite() && (0.0..=2.0e9).contains(&args.stamp),
        "--stamp {} must be seconds between 0 and 2e9",
        args.stamp
    );
    let frame_id = args
        .frame_id
        .clone()
        .unwrap_or_else(|| built_world_frame(&args.graph).unwrap_or_else(|| "map".into()));
    let options = zing3d_viewer::MarkerOptions { frame_id, stamp_ns: (args.stamp * 1e9) as i64, query };
    Ok(zing3d_viewer::ros_markers(graph_json, &options)?)
}

/// The world frame a bag's build used, from the `run_report.json` beside the graph.
fn built_world_frame(graph: &std::path::Path) -> Option<String> {
    let text = std::fs::read_to_string(graph.with_file_name("run_report.json")).ok()?;
    let report: serde_json::Value = serde_json::from_str(&text).ok()?;
    report["source"]["world_frame"].as_str().filter(|f| !f.is_empty()).map(str::to_owned)
}
