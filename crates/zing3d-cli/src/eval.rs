//! `zing3d eval`: score a built `graph.json` against ground truth, either the exact truth of a
//! synthetic scene (`--truth truth.json`) or a reviewer inventory (`--inventory inventory.json`).

use std::path::{Path, PathBuf};

use anyhow::{Context, Result, bail};
use clap::{ArgGroup, Args};
use zing3d_eval::{Inventory, SceneTruth, TruthEvalConfig, evaluate_inventory, evaluate_truth};
use zing3d_graph::SceneGraph;

/// File name of the simulator's report, looked for beside the graph when `--sim-report` is not given.
const SIM_REPORT_FILE: &str = "sim_report.json";
/// File name of the truth inside a directory given to `--truth`.
const TRUTH_FILE: &str = "truth.json";

/// Arguments of `zing3d eval`.
#[derive(Debug, Args)]
#[command(group(ArgGroup::new("reference").required(true).multiple(false).args(["truth", "inventory"])))]
pub struct EvalArgs {
    /// A `graph.json` written by `zing3d build`.
    pub graph: PathBuf,
    /// Exact truth of a synthetic scene: its `truth.json`, or the directory holding it.
    #[arg(long, value_name = "TRUTH_JSON")]
    pub truth: Option<PathBuf>,
    /// Reviewer inventory (`inventory.json`) saying which chunk objects are one physical object.
    #[arg(long, value_name = "INVENTORY_JSON")]
    pub inventory: Option<PathBuf>,
    /// The simulator's report (JSON with a top-level `chunk_precision`); default: `sim_report.json`
    /// beside the graph, when it exists. Only with --truth.
    #[arg(long, value_name = "FILE", conflicts_with = "inventory")]
    pub sim_report: Option<PathBuf>,
    /// Print one JSON object (pretty) on stdout instead of the table.
    #[arg(long)]
    pub json: bool,
}

pub fn run(args: &EvalArgs) -> Result<()> {
    let graph = load_graph(&args.graph)?;
    if let Some(truth_path) = &args.truth {
        let truth_path = if truth_path.is_dir() { truth_path.join(TRUTH_FILE) } else { truth_path.clone() };
        let truth = SceneTruth::load(&truth_path).context("--truth")?;
        let mut report = evaluate_truth(&graph, &truth, &TruthEvalConfig::default());
        report.sim_chunk_precision = sim_chunk_precision(args)?;
        print_report(&report, args.json)
    } else if let Some(inventory_path) = &args.inventory {
        let inventory = Inventory::load(inventory_path).context("--inventory")?;
        print_report(&evaluate_inventory(&graph, &inventory), args.json)
    } else {
        // clap's required group rules this out; kept as an error rather than a panic.
        bail!("give --truth or --inventory");
    }
}

fn load_graph(path: &Path) -> Result<SceneGraph> {
    let text = std::fs::read_to_string(path).with_context(|| format!("cannot read {}", path.display()))?;
    SceneGraph::from_json_str(&text).with_context(|| format!("{} is not a zing3d graph", path.display()))
}

fn print_report<R: serde::Serialize + std::fmt::Display>(report: &R, json: bool) -> Result<()> {
    if json {
        println!("{}", serde_json::to_string_pretty(report).context("cannot write the report as JSON")?);
    } else {
        print!("{report}");
    }
    Ok(())
}

/// The simulator's chunk precision: from `--sim-report`, else from `sim_report.json` beside the graph
/// when that file exists. An explicit file must be readable and hold a numeric `chunk_precision`; a
/// default one that does not is skipped with a warning.
fn sim_chunk_precision(args: &EvalArgs) -> Result<Option<f64>> {
    if let Some(path) = &args.sim_report {
        return read_chunk_precision(path).map(Some);
    }
    let beside = args.graph.parent().unwrap_or_else(|| Path::new("")).join(SIM_REPORT_FILE);
    if !beside.is_file() {
        return Ok(None);
    }
    match read_chunk_precision(&beside) {
        Ok(p) => Ok(Some(p)),
        Err(e) => {
            tracing::warn!("ignoring {}: {e:#}", beside.display());
            Ok(None)
        }
    }
}

fn read_chunk_precision(path: &Path) -> Result<f64> {
    let text = std::fs::read_to_string(path).with_context(|| format!("cannot read {}", path.display()))?;
    let value: serde_json::Value =
        serde_json::from_str(&text).with_context(|| format!("{} is not JSON", path.display()))?;
    match value.get("chunk_precision").and_then(serde_json::Value::as_f64) {
        Some(p) if p.is_finite() => Ok(p),
        _ => bail!("{} has no numeric top-level \"chunk_precision\"", path.display()),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use clap::Parser;

    #[derive(Debug, Parser)]
    struct Cli {
        #[command(flatten)]
        eval: EvalArgs,
    }

    fn parse(args: &[&str]) -> std::result::Result<EvalArgs, clap::Error> {
        Cli::try_parse_from(std::iter::once("eval").chain(args.iter().copied())).map(|c| c.eval)
    }

    #[test]
    fn exactly_one_reference_is_required() {
        assert!(parse(&["g.json"]).is_err());
        assert!(parse(&["g.json", "--truth", "t.json", "--inventory", "i.json"]).is_err());
        assert!(parse(&["g.json", "--inventory", "i.json", "--sim-report", "s.json"]).is_err());
        let a = parse(&["g.json", "--truth", "t.json", "--json"]).expect("valid");
        assert_eq!((a.truth.as_deref(), a.json), (Some(Path::new("t.json")), true));
        assert!(parse(&["g.json", "--inventory", "i.json"]).expect("valid").inventory.is_some());
    }

    #[test]
    fn chunk_precision_is_read_from_the_report_or_beside_the_graph() {
        let dir = tempfile::tempdir().expect("temp dir");
        let graph = dir.path().join("graph.json");
        let args = |sim: Option<PathBuf>| EvalArgs {
            graph: graph.clone(),
            truth: Some(dir.path().join("truth.json")),
            inventory: None,
            sim_report: sim,
            json: false,
        };
        assert_eq!(sim_chunk_precision(&args(None)).expect("no file is fine"), None);
        std::fs::write(dir.path().join(SIM_REPORT_FILE), r#"{"chunk_precision": 0.75, "other": [1]}"#)
            .expect("write");
        assert_eq!(sim_chunk_precision(&args(None)).expect("read"), Some(0.75));
        let bad = dir.path().join("bad.json");
        std::fs::write(&bad, r#"{"chunk_precision": "high"}"#).expect("write");
        let err = sim_chunk_precision(&args(Some(bad.clone()))).expect_err("not a number");
        assert!(format!("{err:#}").contains("bad.json"), "{err:#}");
        std::fs::write(dir.path().join(SIM_REPORT_FILE), "not json").expect("write");
        assert_eq!(sim_chunk_precision(&args(None)).expect("default file skipped"), None);
    }
}
