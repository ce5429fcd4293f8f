//! Navigation queries over synthetic scenes, generated from their exact truth, answered by the offline
//! ranker on graphs built with the simulated VLM (default noise): goal top-1 accuracy per template, how
//! often the goal is kept, mean objects kept, the share of goals given a reachable target, the share of
//! targets within 1 m of the true object, and latency.
//!
//! Templates: object phrases (label + room, colour, "on", functions, "nearest" from a pose: nearest
//! by the truth's own shortest path, ties within 0.3 m all right), room goals ("go to the
//! kitchen": top-1 is the room of the type, "within 1 m" a target inside the true room), constraints
//! that discriminate (a room where the label is in several, a negated room, "next to"), question and
//! function forms ("where can I sit?", "is there a mug?"), and unsatisfiable constraints, whose
//! expected answer is a warning (top-1 there is the share warned; "partial ok" the share whose best
//! partial match is of the kind asked for). "false warn" counts constraint warnings on satisfiable
//! queries; "rooms ok" the share of paths whose `rooms_on_path` names only room types the path truly
//! enters.
//!
//! `cargo bench -p zing3d-synth --bench queries` (a few minutes on 2 cores: it builds three scenes)
#![allow(clippy::unwrap_used)] // a test or bench fails loudly on a broken fixture

use std::collections::{BTreeMap, BTreeSet};
use std::sync::Arc;
use std::time::Instant;

use zing3d_eval::{SceneTruth, TruthEvalConfig, TruthObject, TruthRoom, evaluate_truth};
use zing3d_geometry::nalgebra::Point3;
use zing3d_pipeline::BuildOptions;
use zing3d_query::{GoalKind, OccupancyMap, QueryOptions, QueryResult, answer, answer_with_vlm};
use zing3d_synth::{SimProfile, SimQueryVlm, SimVlm, SynthConfig, TRUTH_FILE, write_dataset};

const SEEDS: [u64; 3] = [1, 2, 3];

/// Kinds that serve the function queries (truth labels).
const SIT: &[&str] = &["sofa", "armchair", "dining chair", "office chair", "bench", "stool"];
const DRINK: &[&str] = &["mug", "cup"];
/// Question and wish forms of functions, with the truth labels that answer them.
const FUNCTION_FORMS: &[(&str, &[&str])] = &[
    ("where can I sit?", SIT),
    ("where can I sleep", &["bed"]),
    ("I want to cook", &["stove"]),
    ("where can I wash my hands?", &["sink", "bathroom sink"]),
    ("I'd like to watch tv", &["tv"]),
    ("where can I throw this away", &["trash can"]),
];
/// Question and request forms around an object's label (`{}`).
const OBJECT_FORMS: &[&str] = &[
    "is there a {}?",
    "find me a {}",
    "where is the {}?",
    "I'm looking for a {}",
    "can you take me to the {} please",
];
/// Room goal phrasings (`{}` the room type).
const ROOM_FORMS: &[&str] = &["go to the {}", "take me to the {}", "where is the {}?"];
/// "next to" cases: an answer within this of an anchor (box gap), every other object of the label
/// beyond `FAR_M` of every anchor, metres (the query's reading is 1.5 m).
const NEAR_M: f64 = 1.0;
const FAR_M: f64 = 2.5;
/// An unsatisfiable "next to": no object of the label within this of any anchor, metres.
const UNSAT_NEAR_M: f64 = 3.0;
/// "the nearest ...": every object whose truth path is within this of the shortest is right, metres.
const NEAREST_TIE_M: f64 = 0.3;
/// Cell of the truth's path grid, metres.
const TRUTH_CELL_M: f64 = 0.05;
/// A robot reaches an object from a free cell within this of its box, metres (the query's reach).
const REACH_M: f64 = 1.0;

/// What a query should be answered with.
enum Expect {
    /// One of these truth objects.
    Object(BTreeSet<u32>),
    /// A room of this type, the target inside it.
    Room(String),
    /// A warning that no object meets the constraints, the best partial match of this truth label.
    Warning(String),
}

struct Case {
    template: &'static str,
    query: String,
    pose: Option<Point3<f64>>,
    expect: Expect,
}

#[derive(Default)]
struct Tally {
    n: usize,
    top1: usize,
    partial_ok: usize,
    false_warnings: usize,
    kept: usize,
    over_max: usize,
    with_pose: usize,
    truth_reachable: usize,
    reachable_of_truth: usize,
    reachable: usize,
    within_1m: usize,
    paths: usize,
    rooms_ok: usize,
    errors: usize,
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
        let vlm = zing3d_vlm::VlmConfig::default().resolve_sim().expect("config");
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
        let cases = cases_of(&truth, &truth_of, options.robot_radius_m);
        let sim_query = SimQueryVlm::open(&dataset, 1.0, seed).expect("sim query");
        let ctx = Ctx { graph: &graph, truth: &truth, truth_of: &truth_of, max_kept: options.max_kept };
        for c in &cases {
            let t = Instant::now();
            let result = answer_with_vlm(&graph, Some(&map), &c.query, c.pose.as_ref(), &options, &sim_query);
            let ms = 1000.0 * t.elapsed().as_secs_f64();
            let tally = sim_tallies.entry(c.template).or_default();
            tally.n += 1;
            tally.ms.push(ms);
            let Ok(r) = result else {
                tally.errors += 1;
                continue;
            };
            sim_tokens.push(r.prompt_tokens);
            score(tally, &r, c, &ctx, options.robot_radius_m, "sim");
        }
        for c in &cases {
            let t = Instant::now();
            let result = answer(&graph, Some(&map), &c.query, c.pose.as_ref(), &options);
            let ms = 1000.0 * t.elapsed().as_secs_f64();
            let tally = tallies.entry(c.template).or_default();
            tally.n += 1;
            tally.ms.push(ms);
            match result {
                Ok(r) => score(tally, &r, c, &ctx, options.robot_radius_m, "offline"),
                Err(_) if std::env::var_os("QUERIES_VERBOSE").is_none() => tally.errors += 1,
                Err(e) => {
                    tally.errors += 1;
                    println!("seed {seed} [{}] {:?}: {e}", c.template, c.query);
                }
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
    println!("room goals skip the VLM (the prompt chooses objects): both tables answer them offline");
}

/// The queries of a scene, generated from its truth (objects the graph holds only).
#[allow(clippy::too_many_lines)]
fn cases_of(truth: &SceneTruth, truth_of: &BTreeMap<u32, u32>, radius_m: f64) -> Vec<Case> {
    let room_type: BTreeMap<u32, String> = truth.rooms.iter().map(|r| (r.id, r.room_type.clone())).collect();
    let type_of = |o: &TruthObject| room_type.get(&o.room).cloned().unwrap_or_default();
    let pose = truth.rooms.first().map(centre);
    let seen: Vec<&TruthObject> =
        truth.objects.iter().filter(|o| truth_of.values().any(|t| *t == o.id)).collect();
    let ids = |f: &dyn Fn(&TruthObject) -> bool| -> BTreeSet<u32> {
        truth.objects.iter().filter(|t| f(t)).map(|t| t.id).collect()
    };
    let mut cases = Vec::new();
    let object = |template, query: String, pose, answers| Case {
        template,
        query,
        pose,
        expect: Expect::Object(answers),
    };
    for o in &seen {
        let room = type_of(o);
        cases.push(object(
            "label + room",
            format!("go to the {} in the {room}", o.label),
            pose,
            ids(&|t| t.label == o.label && t.room == o.room),
        ));
        cases.push(object(
            "attribute",
            format!("the {} {}", o.colour, o.label),
            pose,
            ids(&|t| t.label == o.label && t.colour == o.colour),
        ));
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
        cases.push(object("relation", format!("the {} on the {}", s.label, o.label), pose, answers));
    }
    let of_kinds = |kinds: &[&str]| ids(&|t| kinds.contains(&t.label.as_str()));
    for (q, kinds) in [("somewhere to sit", SIT), ("something to drink from", DRINK)] {
        let answers = of_kinds(kinds);
        if seen.iter().any(|o| answers.contains(&o.id)) {
            cases.push(object("function", q.into(), pose, answers));
        }
    }
    let mut by_label: BTreeMap<&str, Vec<&TruthObject>> = BTreeMap::new();
    for o in &seen {
        by_label.entry(o.label.as_str()).or_default().push(o);
    }
    // "nearest" is nearest by path (docs/query.md): the truth's own paths from the pose, on a grid of
    // its rooms and doorways clear of its furniture. Objects within `NEAREST_TIE_M` of the shortest
    // path are all right (the map's cells and the graph's centroids are a few centimetres off; two
    // chairs of one table a hand apart are no test of the query).
    for r in &truth.rooms {
        let p = centre(r);
        let paths = TruthPaths::from(truth, p, radius_m);
        for (label, objs) in by_label.iter().filter(|(_, v)| v.len() >= 2) {
            let by_path: Vec<(f64, u32)> =
                objs.iter().filter_map(|o| paths.to_object(o).map(|d| (d, o.id))).collect();
            let answers: BTreeSet<u32> = match by_path.iter().map(|x| x.0).min_by(f64::total_cmp) {
                Some(best) => by_path.iter().filter(|x| x.0 <= best + NEAREST_TIE_M).map(|x| x.1).collect(),
                None => {
                    // Nothing reachable: the nearest in a straight line.
                    let d = |o: &TruthObject| (Point3::new(o.centroid[0], o.centroid[1], 0.0) - p).norm();
                    objs.iter().min_by(|a, b| d(a).total_cmp(&d(b))).map(|o| o.id).into_iter().collect()
                }
            };
            cases.push(object("nearest with a pose", format!("the nearest {label}"), Some(p), answers));
        }
    }

    // Room goals, from a room of another type.
    let types: BTreeSet<&str> = truth.rooms.iter().map(|r| r.room_type.as_str()).collect();
    for (k, t) in types.iter().enumerate() {
        let from = truth.rooms.iter().find(|r| r.room_type != *t).map(centre).or(pose);
        let query = ROOM_FORMS[k % ROOM_FORMS.len()].replace("{}", t);
        cases.push(Case { template: "room goal", query, pose: from, expect: Expect::Room((*t).to_string()) });
    }
    // Constraints that discriminate: a label whose kind is in rooms of several types. The kind of a
    // label is every label naming it (`kin`: "sink" takes "bathroom sink"), as the query reads it.
    let kin_ids = |label: &str, f: &dyn Fn(&TruthObject) -> bool| ids(&|t| kin(label, &t.label) && f(t));
    let rooms_of = |label: &str| -> BTreeSet<String> {
        truth.objects.iter().filter(|t| kin(label, &t.label)).map(type_of).collect()
    };
    // Labels whose kind no other label names ("sink" and "bathroom sink" are left out: which one "the
    // bathroom sink in the kitchen" means is a matter of taste).
    let plain = |label: &str| truth.objects.iter().all(|t| t.label == label || !kin(label, &t.label));
    for label in by_label.keys().filter(|l| plain(l)) {
        let rooms = rooms_of(label);
        if rooms.len() < 2 {
            continue;
        }
        for room in &rooms {
            let query = format!("the {label} in the {room}");
            cases.push(object("room constraint", query, pose, kin_ids(label, &|t| type_of(t) == *room)));
            let query = format!("the {label}, not the one in the {room}");
            cases.push(object("negation", query, pose, kin_ids(label, &|t| type_of(t) != *room)));
        }
    }
    // "next to": some of the kind close to an anchor, the others far from every anchor.
    let labels: Vec<&str> = by_label.keys().copied().collect();
    let of_kin = |label: &str| -> Vec<&TruthObject> {
        truth.objects.iter().filter(|t| kin(label, &t.label)).collect()
    };
    for label in labels.iter().filter(|l| plain(l)) {
        let of_label = of_kin(label);
        for anchor in labels.iter().filter(|a| !kin(label, a) && plain(a)) {
            let anchors = of_kin(anchor);
            let gap = |o: &TruthObject| anchors.iter().map(|a| o.box_gap_m(a)).fold(f64::INFINITY, f64::min);
            let near: BTreeSet<u32> = of_label.iter().filter(|o| gap(o) <= NEAR_M).map(|o| o.id).collect();
            let rest_far = of_label.iter().all(|o| near.contains(&o.id) || gap(o) > FAR_M);
            let seen_near = seen.iter().any(|o| near.contains(&o.id));
            if !near.is_empty() && near.len() < of_label.len() && rest_far && seen_near {
                cases.push(object("relation near", format!("the {label} next to the {anchor}"), pose, near));
            }
        }
    }
    // Question and wish forms.
    for (q, kinds) in FUNCTION_FORMS {
        let answers = of_kinds(kinds);
        if seen.iter().any(|o| answers.contains(&o.id)) {
            cases.push(object("question (function)", (*q).into(), pose, answers));
        }
    }
    for (k, label) in labels.iter().enumerate() {
        let query = OBJECT_FORMS[k % OBJECT_FORMS.len()].replace("{}", label);
        cases.push(object("question (object)", query, pose, kin_ids(label, &|_| true)));
    }

    // Unsatisfiable constraints: a warning is the answer, the best partial match of the label.
    let warn = |template, query: String, label: &str| Case {
        template,
        query,
        pose,
        expect: Expect::Warning(label.to_string()),
    };
    for label in &labels {
        let rooms = rooms_of(label);
        if let Some(t) = types.iter().find(|t| !rooms.contains(**t)) {
            cases.push(warn("unsat: room", format!("the {label} in the {t}"), label));
        }
        if rooms.len() == 1
            && let Some(t) = rooms.first()
        {
            cases.push(warn("unsat: negation", format!("the {label}, not the one in the {t}"), label));
        }
        let of_label = of_kin(label);
        let far_anchor = labels
            .iter()
            .filter(|a| !kin(label, a))
            .find(|a| of_kin(a).iter().all(|a| of_label.iter().all(|o| o.box_gap_m(a) > UNSAT_NEAR_M)));
        if let Some(a) = far_anchor {
            cases.push(warn("unsat: relation", format!("the {label} next to the {a}"), label));
        }
    }
    cases
}

/// Whether truth label `b` names the kind label `a` names, as the query reads a kind with
/// constraints (the vocabulary's words, synonyms and hypernyms: "sink" takes "bathroom sink", "cup"
/// takes "mug"; "table lamp" does not take "floor lamp").
fn kin(a: &str, b: &str) -> bool {
    a == b || zing3d_query::rank::label_names_kind(a, b)
}

/// The middle of a truth room's floor.
fn centre(r: &TruthRoom) -> Point3<f64> {
    Point3::new((r.extent_min[0] + r.extent_max[0]) / 2.0, (r.extent_min[1] + r.extent_max[1]) / 2.0, 0.0)
}

/// Whether a truth room's floor holds a point (x, y), grown by `margin_m`.
fn in_room(r: &TruthRoom, p: [f64; 3], margin_m: f64) -> bool {
    p[0] >= r.extent_min[0] - margin_m
        && p[0] <= r.extent_max[0] + margin_m
        && p[1] >= r.extent_min[1] - margin_m
        && p[1] <= r.extent_max[1] + margin_m
}

fn print_table(title: &str, tallies: &BTreeMap<&'static str, Tally>) {
    println!("\n{title}");
    println!(
        "{:<20} {:>4} {:>6} {:>7} {:>5} {:>6} {:>12} {:>7} {:>6} {:>6} {:>5} {:>4} {:>8}",
        "template",
        "n",
        "top-1",
        "partial",
        "kept",
        "reach",
        "of truth-r.",
        "in 1 m",
        "rooms",
        "f.warn",
        ">max",
        "err",
        "ms (med)"
    );
    for (name, t) in tallies {
        let share = |k: usize, n: usize| if n == 0 { f64::NAN } else { k as f64 / n as f64 };
        let mut ms = t.ms.clone();
        ms.sort_by(f64::total_cmp);
        let partial =
            if name.starts_with("unsat") { format!("{:.2}", share(t.partial_ok, t.n)) } else { "-".into() };
        println!(
            "{name:<20} {:>4} {:>6.2} {:>7} {:>5.1} {:>6.2} {:>5.2} of {:>3} {:>7.2} {:>6.2} {:>6} {:>5} {:>4} {:>8.2}",
            t.n,
            share(t.top1, t.n),
            partial,
            t.kept as f64 / t.n.max(1) as f64,
            share(t.reachable, t.with_pose),
            share(t.reachable_of_truth, t.truth_reachable),
            t.truth_reachable,
            share(t.within_1m, t.reachable),
            share(t.rooms_ok, t.paths),
            t.false_warnings,
            t.over_max,
            t.errors,
            ms.get(ms.len() / 2).copied().unwrap_or(f64::NAN)
        );
    }
}

/// Whether the truth has a floor point with the robot's clearance within 1 m of the object: inside a
/// room, clear of every object box standing between 0.1 m and 1.2 m by the radius, and of the walls.
fn truth_reachable(truth: &SceneTruth, id: u32, radius_m: f64) -> bool {
    let Some(o) = truth.objects.iter().find(|o| o.id == id) else { return false };
    let blocks: Vec<&TruthObject> =
        truth.objects.iter().filter(|t| t.aabb_min[2] < 1.2 && t.aabb_max[2] > 0.1).collect();
    let step = 0.05;
    let n = (1.0 / step) as i32;
    for di in -n..=n {
        for dj in -n..=n {
            let x = (o.aabb_min[0] + o.aabb_max[0]) / 2.0
                + f64::from(di) * step * ((o.aabb_max[0] - o.aabb_min[0]) / 2.0 + 1.0);
            let y = (o.aabb_min[1] + o.aabb_max[1]) / 2.0
                + f64::from(dj) * step * ((o.aabb_max[1] - o.aabb_min[1]) / 2.0 + 1.0);
            let dist = |t: &TruthObject| {
                let dx = (t.aabb_min[0] - x).max(0.0).max(x - t.aabb_max[0]);
                let dy = (t.aabb_min[1] - y).max(0.0).max(y - t.aabb_max[1]);
                dx.hypot(dy)
            };
            if dist(o) > 1.0 {
                continue;
            }
            let in_room = truth.rooms.iter().any(|r| in_room(r, [x, y, 0.0], -(radius_m + 0.1)));
            if in_room && blocks.iter().all(|t| dist(t) > radius_m) {
                return true;
            }
        }
    }
    false
}

/// Shortest paths on the truth's floor from one pose: a grid of [`TRUTH_CELL_M`] over the rooms,
/// free where a robot of the radius fits (inside a room, or through a doorway's opening) clear of
/// every object box standing between 0.1 m and 1.2 m; 8-connected Dijkstra.
struct TruthPaths {
    origin: [f64; 2],
    width: usize,
    height: usize,
    /// Path length from the pose per cell (infinite where unreachable or blocked).
    dist: Vec<f64>,
}

impl TruthPaths {
    fn from(truth: &SceneTruth, pose: Point3<f64>, radius_m: f64) -> Self {
        let (mut lo, mut hi) = ([f64::INFINITY; 2], [f64::NEG_INFINITY; 2]);
        for r in &truth.rooms {
            for a in 0..2 {
                lo[a] = lo[a].min(r.extent_min[a] - 0.5);
                hi[a] = hi[a].max(r.extent_max[a] + 0.5);
            }
        }
        let width = ((hi[0] - lo[0]) / TRUTH_CELL_M).ceil().max(1.0) as usize;
        let height = ((hi[1] - lo[1]) / TRUTH_CELL_M).ceil().max(1.0) as usize;
        let at = |c: usize| {
            [
                lo[0] + ((c % width) as f64 + 0.5) * TRUTH_CELL_M,
                lo[1] + ((c / width) as f64 + 0.5) * TRUTH_CELL_M,
            ]
        };
        let blocks: Vec<&TruthObject> =
            truth.objects.iter().filter(|t| t.aabb_min[2] < 1.2 && t.aabb_max[2] > 0.1).collect();
        // A doorway's opening: along its wall, the width less the radius each side; across, the
        // wall's thickness and the radius.
        let openings: Vec<([f64; 2], [f64; 2])> = truth
            .doorways
            .iter()
            .filter_map(|d| {
                let room = |id: u32| truth.rooms.iter().find(|r| r.id == id);
                let (a, b) = (room(d.rooms[0])?, room(d.rooms[1])?);
                let gap =
                    |k: usize| (a.extent_min[k] - b.extent_max[k]).max(b.extent_min[k] - a.extent_max[k]);
                // The wall runs along y where the rooms lie side by side along x.
                let along_y = gap(0) > gap(1);
                let (along, across) = ((d.width_m / 2.0 - radius_m).max(0.0), 0.1 + radius_m);
                let half = if along_y { [across, along] } else { [along, across] };
                Some(([d.position[0], d.position[1]], half))
            })
            .collect();
        let free = |p: [f64; 2]| {
            let in_room = truth.rooms.iter().any(|r| in_room(r, [p[0], p[1], 0.0], -radius_m));
            let in_door =
                openings.iter().any(|(c, h)| (p[0] - c[0]).abs() <= h[0] && (p[1] - c[1]).abs() <= h[1]);
            let clear = blocks.iter().all(|t| {
                let dx = (t.aabb_min[0] - p[0]).max(0.0).max(p[0] - t.aabb_max[0]);
                let dy = (t.aabb_min[1] - p[1]).max(0.0).max(p[1] - t.aabb_max[1]);
                dx.hypot(dy) > radius_m
            });
            (in_room || in_door) && clear
        };
        let open: Vec<bool> = (0..width * height).map(|c| free(at(c))).collect();
        let mut dist = vec![f64::INFINITY; width * height];
        let cell_of = |p: [f64; 2]| {
            let (i, j) = (((p[0] - lo[0]) / TRUTH_CELL_M).floor(), ((p[1] - lo[1]) / TRUTH_CELL_M).floor());
            (i >= 0.0 && j >= 0.0 && (i as usize) < width && (j as usize) < height)
                .then(|| j as usize * width + i as usize)
        };
        // Start at the free cell nearest the pose (within 0.5 m).
        let start = cell_of([pose.x, pose.y]).and_then(|s| {
            let (si, sj) = ((s % width) as i64, (s / width) as i64);
            let k = (0.5 / TRUTH_CELL_M) as i64;
            (-k..=k)
                .flat_map(|dj| (-k..=k).map(move |di| (si + di, sj + dj)))
                .filter(|&(i, j)| i >= 0 && j >= 0 && (i as usize) < width && (j as usize) < height)
                .map(|(i, j)| j as usize * width + i as usize)
                .filter(|&c| open[c])
                .min_by_key(|&c| {
                    let (i, j) = ((c % width) as i64 - si, (c / width) as i64 - sj);
                    i * i + j * j
                })
        });
        if let Some(s) = start {
            let mut heap = std::collections::BinaryHeap::new();
            dist[s] = 0.0;
            heap.push(std::cmp::Reverse((0u64, s)));
            while let Some(std::cmp::Reverse((d_mm, c))) = heap.pop() {
                let d = d_mm as f64 / 1e6;
                if d > dist[c] {
                    continue;
                }
                let (i, j) = ((c % width) as i64, (c / width) as i64);
                for (di, dj) in [(1, 0), (-1, 0), (0, 1), (0, -1), (1, 1), (1, -1), (-1, 1), (-1, -1)] {
                    let (ni, nj) = (i + di, j + dj);
                    if ni < 0 || nj < 0 || ni as usize >= width || nj as usize >= height {
                        continue;
                    }
                    let n = nj as usize * width + ni as usize;
                    let step = if di != 0 && dj != 0 { std::f64::consts::SQRT_2 } else { 1.0 } * TRUTH_CELL_M;
                    if open[n] && d + step < dist[n] {
                        dist[n] = d + step;
                        heap.push(std::cmp::Reverse(((dist[n] * 1e6) as u64, n)));
                    }
                }
            }
        }
        Self { origin: lo, width, height, dist }
    }

    /// The shortest path to a free cell within [`REACH_M`] of the object's box, metres.
    fn to_object(&self, o: &TruthObject) -> Option<f64> {
        let cell = |x: f64, y: f64| {
            (
                ((x - self.origin[0]) / TRUTH_CELL_M).floor() as i64,
                ((y - self.origin[1]) / TRUTH_CELL_M).floor() as i64,
            )
        };
        let (i0, j0) = cell(o.aabb_min[0] - REACH_M, o.aabb_min[1] - REACH_M);
        let (i1, j1) = cell(o.aabb_max[0] + REACH_M, o.aabb_max[1] + REACH_M);
        let mut best = f64::INFINITY;
        for j in j0.max(0)..=j1.min(self.height as i64 - 1) {
            for i in i0.max(0)..=i1.min(self.width as i64 - 1) {
                let (x, y) = (
                    self.origin[0] + (i as f64 + 0.5) * TRUTH_CELL_M,
                    self.origin[1] + (j as f64 + 0.5) * TRUTH_CELL_M,
                );
                let dx = (o.aabb_min[0] - x).max(0.0).max(x - o.aabb_max[0]);
                let dy = (o.aabb_min[1] - y).max(0.0).max(y - o.aabb_max[1]);
                if dx.hypot(dy) <= REACH_M {
                    best = best.min(self.dist[j as usize * self.width + i as usize]);
                }
            }
        }
        best.is_finite().then_some(best)
    }
}

/// What scoring needs of a scene.
struct Ctx<'a> {
    graph: &'a zing3d_graph::SceneGraph,
    truth: &'a SceneTruth,
    truth_of: &'a BTreeMap<u32, u32>,
    max_kept: usize,
}

/// A room name's type: "bedroom #2" -> "bedroom".
fn type_of_name(name: &str) -> &str {
    name.split(" #").next().unwrap_or(name)
}

fn score(t: &mut Tally, r: &QueryResult, c: &Case, ctx: &Ctx<'_>, radius_m: f64, ranker: &str) {
    let truth = ctx.truth;
    // A constraint the goal does not meet, and a warning that names it (the ranker's "nothing meets
    // ...; the best partial match is ...", a VLM's "sim's goal #3 is not in the kitchen").
    let warned = r
        .constraints
        .iter()
        .filter(|c| !c.met)
        .any(|c| r.warnings.iter().any(|w| w.contains(c.constraint.as_str())));
    let goal_truth = (r.goal.kind == GoalKind::Object).then(|| ctx.truth_of.get(&r.goal.id)).flatten();
    let goal_object = goal_truth.and_then(|g| truth.objects.iter().find(|o| o.id == *g));
    let hit = match &c.expect {
        Expect::Object(answers) => {
            t.false_warnings += usize::from(warned);
            goal_truth.is_some_and(|g| answers.contains(g))
        }
        Expect::Room(room_type) => r.goal.kind == GoalKind::Room && type_of_name(&r.goal.label) == room_type,
        Expect::Warning(label) => {
            t.partial_ok += usize::from(warned && goal_object.is_some_and(|o| kin(label, &o.label)));
            warned
        }
    };
    t.top1 += usize::from(hit);
    if !hit && std::env::var_os("QUERIES_VERBOSE").is_some() {
        let got = goal_object.map_or_else(
            || format!("{:?}", r.goal.label),
            |o| format!("truth #{} {:?} in room {}", o.id, o.label, o.room),
        );
        let node = (r.goal.kind == GoalKind::Object)
            .then(|| ctx.graph.object(zing3d_graph::ObjectId(r.goal.id)))
            .flatten();
        let votes = node
            .map(|o| {
                format!(
                    "{:?} conf {:.2}",
                    o.label_votes().iter().collect::<Vec<_>>(),
                    o.evidence_confidence()
                )
            })
            .unwrap_or_default();
        println!("miss {ranker} [{}] {:?}: {got} ({votes}); {:?}", c.template, c.query, r.warnings);
    }
    t.kept += r.kept.len();
    t.over_max += usize::from(r.kept.len() > ctx.max_kept);
    let Some(_) = c.pose else { return };
    t.with_pose += 1;
    if let Expect::Object(answers) = &c.expect
        && answers.iter().any(|a| truth_reachable(truth, *a, radius_m))
    {
        // Of the goals the truth says a robot can stand near, how many got a reachable target.
        t.truth_reachable += 1;
        t.reachable_of_truth += usize::from(r.target.is_some() && r.path_length_m.is_some());
    }
    let (Some(target), Some(_)) = (&r.target, r.path_length_m) else { return };
    t.reachable += 1;
    let p = target.position;
    let within = match &c.expect {
        // Inside a true room of the type asked for.
        Expect::Room(room_type) => {
            truth.rooms.iter().any(|x| x.room_type == *room_type && in_room(x, p, 0.0))
        }
        // Within 1 m (horizontally) of the box of the true object the goal stands for.
        _ => goal_object.is_some_and(|o| {
            let dx = (o.aabb_min[0] - p[0]).max(0.0).max(p[0] - o.aabb_max[0]);
            let dy = (o.aabb_min[1] - p[1]).max(0.0).max(p[1] - o.aabb_max[1]);
            dx.hypot(dy) <= 1.0
        }),
    };
    t.within_1m += usize::from(within);
    // The rooms the path names are room types it truly enters (doorways: 0.15 m of slack).
    t.paths += 1;
    let entered: BTreeSet<&str> = r
        .path
        .iter()
        .flat_map(|p| truth.rooms.iter().filter(|x| in_room(x, *p, 0.15)).map(|x| x.room_type.as_str()))
        .collect();
    t.rooms_ok += usize::from(r.rooms_on_path.iter().all(|n| entered.contains(type_of_name(n))));
}
