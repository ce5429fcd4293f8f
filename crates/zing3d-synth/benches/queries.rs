//! Navigation queries over synthetic scenes, generated from their exact truth, answered by the offline
//! ranker on graphs built with the simulated VLM (default noise): goal top-1 accuracy per template, how
//! often the goal is kept, mean objects kept, the share of goals given a reachable target, the share of
//! targets within 1 m of the true object, and latency.
//!
//! `cargo bench -p zing3d-synth --bench queries` (about a minute on 2 cores)
#![allow(clippy::unwrap_used)] // a test or bench fails loudly on a broken fixture

use std::collections::{BTreeMap, BTreeSet};
use std::sync::Arc;
use std::time::Instant;

use zing3d_eval::{SceneTruth, TruthEvalConfig, evaluate_truth};
use zing3d_geometry::nalgebra::Point3;
use zing3d_pipeline::BuildOptions;
use zing3d_query::{OccupancyMap, QueryOptions, QueryResult, answer, answer_with_vlm};
use zing3d_synth::{SimProfile, SimQueryVlm, SimVlm, SynthConfig, TRUTH_FILE, write_dataset};

const SEEDS: [u64; 3] = [1, 2, 3];

/// Kinds that serve the function queries (truth labels).
const SIT: &[&str] = &["sofa", "armchair", "dining chair", "office chair", "bench", "stool"];
const DRINK: &[&str] = &["mug", "cup"];

struct Case {
    template: &'static str,
    query: String,
    pose: Option<Point3<f64>>,
    /// Truth ids that answer it.
    answers: BTreeSet<u32>,
}

#[derive(Default)]
struct Tally {
    n: usize,
    top1: usize,
    kept: usize,
    over_max: usize,
    with_pose: usize,
    truth_reachable: usize,
    reachable_of_truth: usize,
    reachable: usize,
    within_1m: usize,
    ms: Vec<f64>,
}

fn main() {
    let root = tempfile::tempdir().expect("tempdir");
    let mut tallies: BTreeMap<&'static str, Tally> = BTreeMap::new();
    let mut sim_tallies: BTreeMap<&'static str, Tally> = BTreeMap::new();
    let mut sim_tokens: Vec<u64> = Vec::new();
    let options = QueryOptions::default();
    for seed in SEEDS {
        let dataset = root.path().join(format!("scene{seed}"));
        write_dataset(&SynthConfig { seed, ..SynthConfig::default() }, &dataset, &mut |_, _| {})
            .expect("synth");
        let out = root.path().join(format!("out{seed}"));
        let sim = Arc::new(SimVlm::open(&dataset, SimProfile::with_noise(1.0, 0)).expect("sim"));
        let vlm = zing3d_vlm::VlmConfig::default()
            .resolve(&zing3d_vlm::VlmOverrides {
                backend: Some("sim".into()),
                no_cache: true,
                ..Default::default()
            })
            .expect("config");
        let build = BuildOptions {
            backend: Some(sim as Arc<dyn zing3d_vlm::VlmBackend>),
            write_viewer: false,
            cancel: None,
            ..BuildOptions::new(dataset.clone(), out.clone(), vlm)
        };
        let summary = zing3d_pipeline::build(&build, &mut |_| {}).expect("build");
        let graph =
            zing3d_graph::SceneGraph::from_json_str(&std::fs::read_to_string(&summary.graph_path).unwrap())
                .expect("graph");
        let yaml = std::fs::read_to_string(out.join("map.yaml")).expect("map.yaml");
        let map = OccupancyMap::read(&yaml, std::fs::File::open(out.join("map.pgm")).unwrap()).expect("map");
        let truth = SceneTruth::load(&dataset.join(TRUTH_FILE)).expect("truth");
        let report = evaluate_truth(&graph, &truth, &TruthEvalConfig::default());
        // Node -> the truth object it stands for.
        let truth_of: BTreeMap<u32, u32> =
            report.node_details.iter().filter_map(|d| d.truth.map(|t| (d.node.0, t))).collect();
        let room_type: BTreeMap<u32, String> =
            truth.rooms.iter().map(|r| (r.id, r.room_type.clone())).collect();
        let centre = |r: &zing3d_eval::TruthRoom| {
            Point3::new(
                (r.extent_min[0] + r.extent_max[0]) / 2.0,
                (r.extent_min[1] + r.extent_max[1]) / 2.0,
                0.0,
            )
        };
        let pose = truth.rooms.first().map(centre);
        let seen: Vec<&zing3d_eval::TruthObject> =
            truth.objects.iter().filter(|o| truth_of.values().any(|t| *t == o.id)).collect();
        let mut cases = Vec::new();
        for o in &seen {
            let room = room_type.get(&o.room).cloned().unwrap_or_default();
            let same = |f: &dyn Fn(&zing3d_eval::TruthObject) -> bool| -> BTreeSet<u32> {
                truth.objects.iter().filter(|t| f(t)).map(|t| t.id).collect()
            };
            cases.push(Case {
                template: "label + room",
                query: format!("go to the {} in the {room}", o.label),
                pose,
                answers: same(&|t| t.label == o.label && t.room == o.room),
            });
            cases.push(Case {
                template: "attribute",
                query: format!("the {} {}", o.colour, o.label),
                pose,
                answers: same(&|t| t.label == o.label && t.colour == o.colour),
            });
        }
        for r in truth.relations.iter().filter(|r| r.predicate == "on top of") {
            let (Some(s), Some(o)) = (
                truth.objects.iter().find(|t| t.id == r.subject),
                truth.objects.iter().find(|t| t.id == r.object),
            ) else {
                continue;
            };
            if !seen.iter().any(|x| x.id == s.id) {
                continue;
            }
            let answers: BTreeSet<u32> = truth
                .relations
                .iter()
                .filter(|x| x.predicate == r.predicate)
                .filter(|x| {
                    truth.objects.iter().any(|t| t.id == x.subject && t.label == s.label)
                        && truth.objects.iter().any(|t| t.id == x.object && t.label == o.label)
                })
                .map(|x| x.subject)
                .collect();
            cases.push(Case {
                template: "relation",
                query: format!("the {} on the {}", s.label, o.label),
                pose,
                answers,
            });
        }
        for (q, kinds) in [("somewhere to sit", SIT), ("something to drink from", DRINK)] {
            let answers: BTreeSet<u32> =
                truth.objects.iter().filter(|t| kinds.contains(&t.label.as_str())).map(|t| t.id).collect();
            if seen.iter().any(|o| answers.contains(&o.id)) {
                cases.push(Case { template: "function", query: q.into(), pose, answers });
            }
        }
        for r in &truth.rooms {
            let p = centre(r);
            let mut by_label: BTreeMap<&str, Vec<&zing3d_eval::TruthObject>> = BTreeMap::new();
            for o in &seen {
                by_label.entry(o.label.as_str()).or_default().push(o);
            }
            for (label, objs) in by_label.iter().filter(|(_, v)| v.len() >= 2) {
                let d = |o: &zing3d_eval::TruthObject| {
                    (Point3::new(o.centroid[0], o.centroid[1], 0.0) - p).norm()
                };
                let nearest = objs.iter().min_by(|a, b| d(a).total_cmp(&d(b))).map(|o| o.id).unwrap_or(0);
                cases.push(Case {
                    template: "nearest with a pose",
                    query: format!("the nearest {label}"),
                    pose: Some(p),
                    answers: [nearest].into(),
                });
            }
        }
        let sim_query = SimQueryVlm::open(&dataset, 1.0, seed).expect("sim query");
        for c in &cases {
            let t = Instant::now();
            let result = answer_with_vlm(&graph, Some(&map), &c.query, c.pose.as_ref(), &options, &sim_query);
            let ms = 1000.0 * t.elapsed().as_secs_f64();
            let tally = sim_tallies.entry(c.template).or_default();
            tally.n += 1;
            tally.ms.push(ms);
            let Ok(r) = result else { continue };
            sim_tokens.push(r.prompt_tokens);
            score(tally, &r, c, &truth_of, &truth, options.max_kept);
            if c.pose.is_some()
                && c.answers.iter().any(|a| truth_reachable(&truth, *a, options.robot_radius_m))
            {
                tally.truth_reachable += 1;
                tally.reachable_of_truth += usize::from(r.target.is_some() && r.path_length_m.is_some());
            }
        }
        for c in cases {
            let t = Instant::now();
            let result = answer(&graph, Some(&map), &c.query, c.pose.as_ref(), &options);
            let ms = 1000.0 * t.elapsed().as_secs_f64();
            let tally = tallies.entry(c.template).or_default();
            tally.n += 1;
            tally.ms.push(ms);
            let Ok(r) = result else { continue };
            score(tally, &r, &c, &truth_of, &truth, options.max_kept);
            // Of the goals the truth says a robot can stand near, how many got a reachable target.
            if c.pose.is_some()
                && c.answers.iter().any(|a| truth_reachable(&truth, *a, options.robot_radius_m))
            {
                tally.truth_reachable += 1;
                tally.reachable_of_truth += usize::from(r.target.is_some() && r.path_length_m.is_some());
            }
        }
    }
    print_table("offline ranker", &tallies);
    print_table("sim (task_prune.v1 prompt, simulated VLM, 5 % wrong goals)", &sim_tallies);
    sim_tokens.sort_unstable();
    println!(
        "sim prompt tokens (estimated by the simulator, 4 characters a token): median {}, max {}",
        sim_tokens.get(sim_tokens.len() / 2).copied().unwrap_or(0),
        sim_tokens.last().copied().unwrap_or(0)
    );
    println!("offline ranker: 0 prompt tokens; the goal is always among the kept set (it heads it)");
}

fn print_table(title: &str, tallies: &BTreeMap<&'static str, Tally>) {
    println!("\n{title}");
    println!(
        "{:<22} {:>5} {:>7} {:>8} {:>11} {:>16} {:>11} {:>8} {:>9}",
        "template", "n", "top-1", "kept", "reachable", "of truth-reach.", "within 1 m", "> max", "ms (med)"
    );
    for (name, t) in tallies {
        let share = |k: usize, n: usize| if n == 0 { f64::NAN } else { k as f64 / n as f64 };
        let mut ms = t.ms.clone();
        ms.sort_by(f64::total_cmp);
        println!(
            "{name:<22} {:>5} {:>7.2} {:>8.1} {:>11.2} {:>9.2} of {:>3} {:>11.2} {:>8} {:>9.2}",
            t.n,
            share(t.top1, t.n),
            t.kept as f64 / t.n.max(1) as f64,
            share(t.reachable, t.with_pose),
            share(t.reachable_of_truth, t.truth_reachable),
            t.truth_reachable,
            share(t.within_1m, t.reachable),
            t.over_max,
            ms.get(ms.len() / 2).copied().unwrap_or(f64::NAN)
        );
    }
}

/// Whether the truth has a floor point with the robot's clearance within 1 m of the object: inside a
/// room, clear of every object box standing between 0.1 m and 1.2 m by the radius, and of the walls.
fn truth_reachable(truth: &SceneTruth, id: u32, radius_m: f64) -> bool {
    let Some(o) = truth.objects.iter().find(|o| o.id == id) else { return false };
    let blocks: Vec<&zing3d_eval::TruthObject> =
        truth.objects.iter().filter(|t| t.aabb_min[2] < 1.2 && t.aabb_max[2] > 0.1).collect();
    let step = 0.05;
    let n = (1.0 / step) as i32;
    for di in -n..=n {
        for dj in -n..=n {
            let x = (o.aabb_min[0] + o.aabb_max[0]) / 2.0
                + f64::from(di) * step * ((o.aabb_max[0] - o.aabb_min[0]) / 2.0 + 1.0);
            let y = (o.aabb_min[1] + o.aabb_max[1]) / 2.0
                + f64::from(dj) * step * ((o.aabb_max[1] - o.aabb_min[1]) / 2.0 + 1.0);
            let dist = |t: &zing3d_eval::TruthObject| {
                let dx = (t.aabb_min[0] - x).max(0.0).max(x - t.aabb_max[0]);
                let dy = (t.aabb_min[1] - y).max(0.0).max(y - t.aabb_max[1]);
                dx.hypot(dy)
            };
            if dist(o) > 1.0 {
                continue;
            }
            let in_room = truth.rooms.iter().any(|r| {
                x >= r.extent_min[0] + radius_m + 0.1
                    && x <= r.extent_max[0] - radius_m - 0.1
                    && y >= r.extent_min[1] + radius_m + 0.1
                    && y <= r.extent_max[1] - radius_m - 0.1
            });
            if in_room && blocks.iter().all(|t| dist(t) > radius_m) {
                return true;
            }
        }
    }
    false
}

fn score(
    t: &mut Tally,
    r: &QueryResult,
    c: &Case,
    truth_of: &BTreeMap<u32, u32>,
    truth: &SceneTruth,
    max_kept: usize,
) {
    let goal_truth = truth_of.get(&r.goal.id);
    if goal_truth.is_some_and(|g| c.answers.contains(g)) {
        t.top1 += 1;
    }
    t.kept += r.kept.len();
    t.over_max += usize::from(r.kept.len() > max_kept);
    if c.pose.is_some() {
        t.with_pose += 1;
        if let (Some(target), Some(_)) = (&r.target, r.path_length_m) {
            t.reachable += 1;
            // Within 1 m (horizontally) of the box of the true object the goal stands for.
            if let Some(o) = goal_truth.and_then(|g| truth.objects.iter().find(|o| o.id == *g)) {
                let p = target.position;
                let dx = (o.aabb_min[0] - p[0]).max(0.0).max(p[0] - o.aabb_max[0]);
                let dy = (o.aabb_min[1] - p[1]).max(0.0).max(p[1] - o.aabb_max[1]);
                if dx.hypot(dy) <= 1.0 {
                    t.within_1m += 1;
                }
            }
        }
    }
}
