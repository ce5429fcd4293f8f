//! `zing3d view`: the self-contained viewer page of any graph.json.

use std::path::PathBuf;

use anyhow::{Context, Result};
use clap::Args;

/// Arguments of `zing3d view`.
#[derive(Debug, Args)]
pub struct ViewArgs {
    /// A graph.json written by `zing3d build`.
    pub graph: PathBuf,
    /// The page to write (opens from file:// with no network).
    #[arg(long)]
    pub out: PathBuf,
    /// Page title (default: from the graph).
    #[arg(long)]
    pub title: Option<String>,
    /// Leave the object point clouds out of the page.
    #[arg(long)]
    pub no_clouds: bool,
    /// Most cloud points drawn (subsampled evenly).
    #[arg(long, default_value_t = zing3d_viewer::DEFAULT_MAX_CLOUD_POINTS)]
    pub max_points: usize,
    /// A query result (`zing3d query --json > result.json`) to show: goal, kept objects, target, path.
    #[arg(long)]
    pub query: Option<PathBuf>,
}

pub fn run(args: &ViewArgs) -> Result<()> {
    let text = std::fs::read_to_string(&args.graph)
        .with_context(|| format!("cannot read {}", args.graph.display()))?;
    let query = match &args.query {
        Some(p) => {
            let t = std::fs::read_to_string(p).with_context(|| format!("cannot read {}", p.display()))?;
            Some(serde_json::from_str(&t).with_context(|| format!("{} is not JSON", p.display()))?)
        }
        None => None,
    };
    let options = zing3d_viewer::ViewerOptions {
        title: args.title.clone(),
        include_clouds: !args.no_clouds,
        max_cloud_points: args.max_points,
        query,
    };
    let html = zing3d_viewer::viewer_html(&text, &options)
        .with_context(|| format!("cannot make a page of {}", args.graph.display()))?;
    zing3d_io::write_atomic(&args.out, html.as_bytes())
        .with_context(|| format!("cannot write {}", args.out.display()))?;
    eprintln!("viewer: {}", args.out.display());
    Ok(())
}
