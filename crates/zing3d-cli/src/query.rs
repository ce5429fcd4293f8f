//! `zing3d query`: a navigation query against a built graph: goal, reachable target, pruned set.

use std::path::PathBuf;

use anyhow::{Context, Result, bail};
use clap::Args;
use zing3d_geometry::nalgebra::Point3;
use zing3d_query::QueryOptions;

use crate::args::VlmArgs;

/// Arguments of `zing3d query`.
#[derive(Debug, Args)]
pub struct QueryArgs {
    /// The graph.json of a build.
    pub graph: PathBuf,
    /// The query, e.g. "go near the sofa", "the mug on the kitchen table", "somewhere to sit".
    pub query: String,
    /// The robot's position `x,y,z` in the graph's world frame (a fourth value, the yaw, is accepted
    /// and ignored: the path does not depend on it).
    #[arg(long, value_parser = parse_pose, allow_hyphen_values = true)]
    pub pose: Option<Point3<f64>>,
    /// The traversability map (map.yaml, beside its map.pgm); default: the map graph.json names.
    #[arg(long)]
    pub map: Option<PathBuf>,
    /// Goal chooser: `--vlm offline` (the default: the ranker, no network) or a VLM backend (gemini,
    /// openai) with its flags; when the VLM call or its answer fails, the ranker answers and says so.
    #[command(flatten)]
    pub vlm: VlmArgs,
    /// At most this many objects besides the goal.
    #[arg(long, default_value_t = QueryOptions::default().max_kept)]
    pub max: usize,
    /// The robot's radius, metres.
    #[arg(long, default_value_t = QueryOptions::default().robot_radius_m)]
    pub robot_radius: f64,
    /// With `--vlm sim`: the synthetic dataset whose truth the simulator answers from (default: the
    /// dataset named by run_report.json beside the graph).
    #[arg(long)]
    pub sim_dataset: Option<PathBuf>,
    /// With `--vlm sim`: noise of the simulated answers (1 = 5 % wrong goals).
    #[arg(long, default_value_t = 1.0)]
    pub sim_noise: f64,
    /// With `--vlm sim`: seed of the simulated answers.
    #[arg(long, default_value_t = 0)]
    pub sim_seed: u64,
    /// Print the result as JSON.
    #[arg(long)]
    pub json: bool,
}

pub fn run(args: &QueryArgs) -> Result<()> {
    let text = std::fs::read_to_string(&args.graph)
        .with_context(|| format!("cannot read {}", args.graph.display()))?;
    let graph = zing3d_graph::SceneGraph::from_json_str(&text)
        .with_context(|| format!("bad graph {}", args.graph.display()))?;
    // --map, else the maps the graph's storeys name, else the map the graph names (relative to it,
    // and kept inside its folder), else map.yaml beside it.
    let maps = match &args.map {
        Some(yaml_path) if yaml_path.is_file() => vec![zing3d_pipeline::read_map(yaml_path)?],
        Some(yaml_path) => bail!("no map at {}", yaml_path.display()),
        None => zing3d_pipeline::read_maps_beside(&args.graph, &graph)?,
    };
    let pose = args.pose;
    let options =
        QueryOptions { max_kept: args.max, robot_radius_m: args.robot_radius, ..Default::default() };
    let offline = || zing3d_query::answer(&graph, &maps[..], &args.query, pose.as_ref(), &options);
    let result = match args.vlm.vlm.as_deref() {
        None | Some("offline") => offline()?,
        Some("sim") => {
            let dataset = match &args.sim_dataset {
                Some(d) => d.clone(),
                None => {
                    let report = args.graph.with_file_name("run_report.json");
                    let text = std::fs::read_to_string(&report).with_context(|| {
                        format!("--vlm sim needs --sim-dataset (no {})", report.display())
                    })?;
                    let v: serde_json::Value = serde_json::from_str(&text)?;
                    let named =
                        PathBuf::from(v["dataset"].as_str().context("run_report.json names no dataset")?);
                    // The report may name the dataset's manifest file rather than its folder.
                    if named.is_file() { named.parent().map(PathBuf::from).unwrap_or(named) } else { named }
                }
            };
            let sim = zing3d_synth::SimQueryVlm::open(&dataset, args.sim_noise, args.sim_seed)
                .context("--vlm sim")?;
            zing3d_query::answer_with_vlm(&graph, &maps[..], &args.query, pose.as_ref(), &options, &sim)?
        }
        Some(_) => {
            let config = args.vlm.resolve()?;
            match zing3d_vlm::build_backend(&config) {
                Ok(backend) => {
                    let cache = config.cache_dir.as_ref().and_then(|d| zing3d_vlm::AnswerCache::open(d).ok());
                    zing3d_query::answer_with_vlm_cached(
                        &graph,
                        &maps[..],
                        &args.query,
                        pose.as_ref(),
                        &options,
                        backend.as_ref(),
                        cache.as_ref(),
                    )?
                }
                Err(e) => {
                    let mut r = offline()?;
                    r.warnings.push(format!("the VLM could not be used: {e}; the offline ranker chose"));
                    r
                }
            }
        }
    };
    if args.json {
        println!("{}", serde_json::to_string_pretty(&result)?);
    } else {
        print!("{}", result.summary());
    }
    Ok(())
}

/// `--pose x,y,z[,yaw_deg]`: three or four finite numbers, the position within
/// [`zing3d_geometry::MAX_TRANSLATION_M`] of the origin as every pose is (a malformed one is a usage
/// error, exit 2).
fn parse_pose(p: &str) -> std::result::Result<Point3<f64>, String> {
    let v: Vec<f64> = p
        .split(',')
        .map(|x| x.trim().parse::<f64>())
        .collect::<std::result::Result<_, _>>()
        .map_err(|e| format!("expected x,y,z[,yaw_deg]: {e}"))?;
    if !(3..=4).contains(&v.len()) || v.iter().any(|x| !x.is_finite()) {
        return Err(format!("expected three or four finite numbers x,y,z[,yaw_deg], got {}", v.len()));
    }
    let position = Point3::new(v[0], v[1], v[2]);
    let max = zing3d_geometry::MAX_TRANSLATION_M;
    if position.coords.norm() > max {
        return Err(format!("the position is more than {max:e} m from the origin (the bound on every pose)"));
    }
    Ok(position)
}

#[cfg(test)]
mod tests {
    use super::*;
    use clap::Parser;

    #[derive(Debug, Parser)]
    struct Cli {
        #[command(flatten)]
        query: QueryArgs,
    }

    #[test]
    fn a_pose_of_1e308_is_a_usage_error() {
        let err = Cli::try_parse_from(["query", "g.json", "q", "--pose", "1e308,0,0"]).expect_err("refused");
        assert_eq!(err.kind(), clap::error::ErrorKind::ValueValidation, "{err}");
        assert!(err.to_string().contains("from the origin"), "{err}");
        assert!(Cli::try_parse_from(["query", "g.json", "q", "--pose", "1e5,0,0"]).is_ok());
    }

    #[test]
    fn flags_left_out_take_the_query_defaults() {
        let a = Cli::try_parse_from(["query", "graph.json", "go near the sofa"]).expect("valid").query;
        let d = QueryOptions::default();
        assert_eq!((a.max, a.robot_radius), (d.max_kept, d.robot_radius_m));
        let a = Cli::try_parse_from(["query", "g.json", "q", "--max", "3", "--robot-radius", "0.5"])
            .expect("valid")
            .query;
        assert_eq!((a.max, a.robot_radius), (3, 0.5));
    }
}
