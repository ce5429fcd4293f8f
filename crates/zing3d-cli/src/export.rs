//! `zing3d export`: a built `graph.json` to GraphML, node-link JSON, DOT or PLY.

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
}

impl ExportFormat {
    /// The graph crate's format (the one switch over the writers).
    fn format(self) -> zing3d_graph::ExportFormat {
        match self {
            Self::Graphml => zing3d_graph::ExportFormat::Graphml,
            Self::NodeLink => zing3d_graph::ExportFormat::NodeLink,
            Self::Dot => zing3d_graph::ExportFormat::Dot,
            Self::Ply => zing3d_graph::ExportFormat::Ply,
        }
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
}

pub fn run(args: &ExportArgs) -> Result<()> {
    let text = std::fs::read_to_string(&args.graph)
        .with_context(|| format!("cannot read {}", args.graph.display()))?;
    let graph = SceneGraph::from_json_str(&text)
        .with_context(|| format!("{} is not a zing3d graph", args.graph.display()))?;
    let mut bytes = Vec::new();
    let out = &mut bytes;
    let options = ExportOptions { include_contradicted: args.include_contradicted };
    let color_mode = if args.original_colors { PlyColorMode::Original } else { PlyColorMode::PerObject };
    graph.export(args.to.format(), out, &options, &PlyOptions { color_mode, ..PlyOptions::default() })?;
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
