//! Task-guided queries over a zing3d scene graph (the paper's Section III-E): the goal a navigation
//! query means, the few objects relevant to it, and a reachable place to go to.
//!
//! # Concepts
//! - [`parse`]: the query language: scaffolding of orders, questions and wishes ("where can I sit?",
//!   "I want to cook", "is there a mug?") stripped, functions mapped to the kinds that serve them, a
//!   room alone read as a room goal ("go to the kitchen"), room and relation constraints split off,
//!   negated ones too ("not the one in the bedroom").
//! - [`constraint`]: what a constraint means on the graph ("in the kitchen": the room whose region
//!   holds the object; "next to": within 1.5 m closest distance; "on", "under", "inside": an edge
//!   or the geometry). Constraints filter the goal's candidates; when none meets them all, the best
//!   partial match is the goal and a warning says so.
//! - [`region`]: rooms on the floor (their regions, else their extents' footprints) and the rooms a
//!   path passes through.
//! - [`rank`]: the offline goal ranker (labels, synonyms, descriptions, colours, functions, the
//!   constraints); the default with no VLM, and the fallback when a VLM call fails.
//! - [`map`]: the 2D traversability map of the explored space ([`OccupancyMap`], ROS `map_server`
//!   files) and path distances on it: an object behind a wall is not near.
//! - [`floors`]: storeys: one map per storey ([`FloorMaps`]), the robot's and the goal's storey,
//!   the path over the stairs between them (`floors_on_path`, `stairs_on_path`).
//! - [`vlm`]: the goal chosen by a VLM from a compact text of the graph (candidates pre-selected by the
//!   ranker to keep the prompt small), falling back to the ranker when the call or its answer fails.
//! - [`answer`]: the whole query: goal (an object, or a room), navigation target (a free cell with
//!   the robot's clearance from which the goal is visible, within `target_max_m` of it; for a room, a
//!   cell inside it a little past the doorway the path comes through), path length from the pose,
//!   the pruned set of at most `max_kept` other objects with the reason each was kept, their
//!   relations, the rooms the path passes through, and the query's constraints, met or not.
//!
//! # Example
//! ```no_run
//! # fn main() -> Result<(), Box<dyn std::error::Error>> {
//! let graph = zing3d_graph::SceneGraph::from_json_str(&std::fs::read_to_string("out/graph.json")?)?;
//! let yaml = std::fs::read_to_string("out/map.yaml")?;
//! let map = zing3d_query::OccupancyMap::read(&yaml, std::fs::File::open("out/map.pgm")?)?;
//! let pose = zing3d_geometry::nalgebra::Point3::new(1.0, 2.0, 0.0);
//! let result = zing3d_query::answer(&graph, Some(&map), "go near the sofa", Some(&pose), &Default::default())?;
//! println!("{}", result.summary());
//! # Ok(()) }
//! ```
#![deny(missing_docs)]

pub mod constraint;
mod error;
pub mod floors;
pub mod map;
mod nav;
pub mod parse;
pub mod rank;
pub mod region;
mod room_goal;
pub mod vlm;

use serde::{Deserialize, Serialize};
use zing3d_geometry::nalgebra::Point3;
use zing3d_graph::{ObjectId, SceneGraph};

pub use constraint::ConstraintCheck;
pub use error::{QueryError, Result};
pub use floors::{FloorMaps, StairOnPath};
pub use map::{Cell, OccupancyMap};
pub use vlm::{answer_with_vlm, answer_with_vlm_cached, graph_text};

/// The largest robot radius a query takes, metres (a robot of a room's size plans nothing).
pub const MAX_ROBOT_RADIUS_M: f64 = 5.0;
/// The largest search distance a query takes (target from the goal, start from the pose), metres.
pub const MAX_DISTANCE_M: f64 = 100.0;

/// Settings of a query.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct QueryOptions {
    /// At most this many objects besides the goal are kept (the paper keeps 8).
    pub max_kept: usize,
    /// The robot's radius, metres: cells closer than this to an obstacle are not free for it.
    pub robot_radius_m: f64,
    /// The navigation target lies at most this far from the goal's box, metres.
    pub target_max_m: f64,
    /// Kept objects are within this path distance of the pose, metres (with a pose and a map).
    pub path_budget_m: f64,
    /// Objects within this distance of the goal's box count as its neighbours, metres.
    pub neighbour_m: f64,
    /// Plan through cells never seen (at twice the cost), as ROS navigation planners do by default.
    pub allow_unknown: bool,
    /// A VLM is shown at most this many objects (the ranker's best and the objects related to them,
    /// up to twice this): the prompt's token budget.
    pub max_prompt_objects: usize,
    /// The path starts at the free cell nearest the pose, within this, metres (the floor right under
    /// a camera is rarely in its view).
    pub start_search_m: f64,
}

impl Default for QueryOptions {
    fn default() -> Self {
        Self {
            max_kept: 8,
            robot_radius_m: 0.2,
            target_max_m: 1.0,
            path_budget_m: 20.0,
            neighbour_m: 1.5,
            start_search_m: 2.0,
            allow_unknown: true,
            max_prompt_objects: 40,
        }
    }
}

/// What a goal is.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum GoalKind {
    /// An object of the graph.
    #[default]
    Object,
    /// A room of the graph ("go to the kitchen").
    Room,
}

/// The goal: an object, or a room.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Goal {
    /// An object or a room (`object` when absent: results written before rooms were goals).
    #[serde(default)]
    pub kind: GoalKind,
    /// Its id: an object id, or a room id when `kind` is `room`.
    pub id: u32,
    /// Its label (a room's name: "bedroom #2").
    pub label: String,
    /// Its room's name (the room itself for a room).
    pub room: Option<String>,
    /// Its centroid, world frame (a room's: the middle of its region or extent, at floor height).
    pub centroid: [f64; 3],
    /// Its ranking score and what counted.
    pub score: f64,
    /// Why it was chosen.
    pub why: Vec<String>,
}

/// Where to go.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Target {
    /// A free floor point, world frame.
    pub position: [f64; 3],
    /// The heading that faces the goal, degrees about up (in the map frame, from +x).
    pub yaw_deg: f64,
    /// Horizontal distance from the target to the nearest of the goal's points, metres.
    pub distance_to_goal_m: f64,
}

/// An object kept besides the goal.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Kept {
    /// Its id.
    pub id: u32,
    /// Its label.
    pub label: String,
    /// Why it was kept.
    pub reason: String,
    /// Path distance from the pose, metres, where known.
    pub path_distance_m: Option<f64>,
}

/// A relation among the kept objects.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct KeptRelation {
    /// Subject id.
    pub subject: u32,
    /// Predicate.
    pub predicate: String,
    /// Object id.
    pub object: u32,
}

/// What the VLM call of a query cost.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct VlmUsage {
    /// Backend name.
    pub backend: String,
    /// Model name.
    pub model: String,
    /// Prompt version.
    pub prompt_version: String,
    /// Tokens (of the original call when the answer came from the cache).
    pub tokens: zing3d_vlm::TokenUsage,
    /// Latency, milliseconds (0 from the cache).
    pub latency_ms: f64,
    /// HTTP requests made, retries included (0 from the cache and for local backends).
    pub http_requests: u32,
    /// Request body size, bytes.
    pub request_bytes: usize,
    /// The answer came from the on-disk cache.
    pub cached: bool,
    /// Why the call or its answer failed, when it did (the ranker answered then).
    pub error: Option<String>,
}

/// The answer to a query.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct QueryResult {
    /// The query as asked.
    pub query: String,
    /// Who chose the goal: `offline` (the ranker) or a VLM.
    pub ranker: String,
    /// The goal.
    pub goal: Goal,
    /// Where to go, when a map is known and a free cell near the goal is.
    pub target: Option<Target>,
    /// Path length from the pose to the target, metres (with a pose and a map).
    pub path_length_m: Option<f64>,
    /// The path, world frame, a point per cell (with a pose and a map).
    pub path: Vec<[f64; 3]>,
    /// Rooms the path passes through, in order (of every storey it crosses).
    pub rooms_on_path: Vec<String>,
    /// The storeys the path crosses, in order, when it changes storey over stairs (empty otherwise).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub floors_on_path: Vec<u32>,
    /// The flights of stairs the path takes, in order (empty when it stays on one storey).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub stairs_on_path: Vec<StairOnPath>,
    /// Objects kept besides the goal (at most `max_kept`).
    pub kept: Vec<Kept>,
    /// Relations among the goal and the kept objects.
    pub relations: Vec<KeptRelation>,
    /// The query's constraints ("in the kitchen", "next to the sofa"), each met by the goal or not;
    /// when one is not, no object meets them all and `warnings` says so.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub constraints: Vec<ConstraintCheck>,
    /// Prompt tokens spent choosing the goal (0 offline).
    pub prompt_tokens: u64,
    /// The VLM call that chose the goal, for accounting (none offline).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub vlm: Option<VlmUsage>,
    /// What was doubtful.
    #[serde(default)]
    pub warnings: Vec<String>,
}

impl QueryResult {
    /// A few lines for people.
    pub fn summary(&self) -> String {
        let kind = if self.goal.kind == GoalKind::Room { "room " } else { "" };
        let mut s = format!(
            "goal: {kind}#{} {:?}{} (score {:.2}: {})\n",
            self.goal.id,
            self.goal.label,
            self.goal
                .room
                .as_ref()
                .filter(|_| kind.is_empty())
                .map(|r| format!(" in {r}"))
                .unwrap_or_default(),
            self.goal.score,
            self.goal.why.join(", ")
        );
        match &self.target {
            Some(t) => {
                s += &format!(
                    "target: ({:.2}, {:.2}, {:.2}) facing {:.0} deg, {:.2} m from the goal",
                    t.position[0], t.position[1], t.position[2], t.yaw_deg, t.distance_to_goal_m
                );
                if let Some(l) = self.path_length_m {
                    s += &format!(", path {l:.2} m");
                }
                if !self.rooms_on_path.is_empty() {
                    s += &format!(" through {}", self.rooms_on_path.join(" -> "));
                }
                if !self.floors_on_path.is_empty() {
                    let f: Vec<String> = self.floors_on_path.iter().map(|k| format!("floor {k}")).collect();
                    s += &format!(" over the stairs: {}", f.join(" -> "));
                }
                s += "\n";
            }
            None => s += "target: none (see the warnings)\n",
        }
        if let Some(u) = &self.vlm {
            s += &format!(
                "vlm: {} {} ({}): {} tokens in, {} out, {:.0} ms{}{}\n",
                u.backend,
                u.model,
                u.prompt_version,
                u.tokens.input_tokens,
                u.tokens.output_tokens,
                u.latency_ms,
                if u.cached { ", from the cache" } else { "" },
                u.error.as_ref().map(|e| format!(", failed: {e}")).unwrap_or_default()
            );
        }
        let n = self.kept.len();
        s += &format!("kept {n} {}:\n", if n == 1 { "object" } else { "objects" });
        for k in &self.kept {
            s += &format!("  #{} {:?}: {}\n", k.id, k.label, k.reason);
        }
        for c in &self.constraints {
            s += &format!("{} {}: {}\n", if c.met { "met:" } else { "unmet:" }, c.constraint, c.detail);
        }
        for w in &self.warnings {
            s += &format!("warning: {w}\n");
        }
        s
    }
}

/// Answers a query with the offline ranker: goal, target, path, pruned set.
///
/// `maps`: no map (`None`), one (`Some(&map)`), or one per storey (`&maps[..]`, see [`FloorMaps`]):
/// the path then crosses storeys over the graph's stairs ([`floors`]).
pub fn answer<'m>(
    graph: &SceneGraph,
    maps: impl Into<FloorMaps<'m>>,
    query: &str,
    pose: Option<&Point3<f64>>,
    options: &QueryOptions,
) -> Result<QueryResult> {
    let present = without_removed(graph);
    let mut r =
        answer_inner(present.as_ref().map_or(graph, |(g, _)| g), &maps.into(), query, pose, options, None)?;
    note_removed(&mut r, present.as_ref());
    Ok(r)
}

/// The graph without the objects marked removed (evidence of absence: they are history, not goals
/// or neighbours), and a sentence naming them; `None` when none is.
pub(crate) fn without_removed(graph: &SceneGraph) -> Option<(SceneGraph, String)> {
    let gone: Vec<(zing3d_graph::ObjectId, String)> = graph
        .objects()
        .filter(|(_, o)| o.removed.is_some())
        .map(|(id, o)| (id, o.label().to_owned()))
        .collect();
    if gone.is_empty() {
        return None;
    }
    let mut g = graph.clone();
    for (id, _) in &gone {
        g.remove_object(*id);
    }
    let names: Vec<String> = gone.iter().map(|(id, l)| format!("#{} {l:?}", id.0)).collect();
    let sentence = format!(
        "{} marked removed (later views saw through where {} stood) left out: {}",
        if gone.len() == 1 { "1 object".to_string() } else { format!("{} objects", gone.len()) },
        if gone.len() == 1 { "it" } else { "they" },
        names.join(", ")
    );
    Some((g, sentence))
}

/// Adds the sentence of [`without_removed`] to a result's warnings.
pub(crate) fn note_removed(r: &mut QueryResult, present: Option<&(SceneGraph, String)>) {
    if let Some((_, sentence)) = present {
        r.warnings.push(sentence.clone());
    }
}

/// A goal and relevant objects chosen elsewhere (by a VLM), with the chooser's name.
pub(crate) struct Chosen {
    pub(crate) goal: ObjectId,
    pub(crate) relevant: Vec<(ObjectId, String)>,
    pub(crate) ranker: String,
}

pub(crate) fn answer_inner(
    graph: &SceneGraph,
    maps: &FloorMaps<'_>,
    query: &str,
    pose: Option<&Point3<f64>>,
    options: &QueryOptions,
    forced: Option<Chosen>,
) -> Result<QueryResult> {
    // Written so that NaN fails too (a NaN radius used to pass `< 0.0` and inflate nothing).
    let radius_ok = (0.0..=MAX_ROBOT_RADIUS_M).contains(&options.robot_radius_m);
    let target_ok = options.target_max_m > 0.0 && options.target_max_m <= MAX_DISTANCE_M;
    let search_ok = (0.0..=MAX_DISTANCE_M).contains(&options.start_search_m);
    if !(radius_ok && target_ok && search_ok) {
        return Err(QueryError::InvalidArgument(format!(
            "robot_radius_m must be 0 to {MAX_ROBOT_RADIUS_M} m (got {}), target_max_m above 0 and at most {MAX_DISTANCE_M} m (got {}), start_search_m 0 to {MAX_DISTANCE_M} m (got {})",
            options.robot_radius_m, options.target_max_m, options.start_search_m
        )));
    }
    let parsed = parse::parse(query, &room_types(graph));
    let scene = constraint::Scene::new(graph, &parsed);
    let mut warnings = Vec::new();
    let planner = floors::Planner::new(graph, maps.clone(), pose, options, &mut warnings);
    if let (Some(room), None) = (&parsed.room_goal, &forced) {
        return room_goal::answer_room(&scene, &planner, &parsed, room, query, options, warnings);
    }
    let ranked = rank::rank_in(&scene, &parsed);
    let best = ranked.first().ok_or_else(|| QueryError::NoGoal(query.to_string()))?;
    let forced_scored = forced.as_ref().map(|f| {
        let why = vec![format!("chosen by {}", f.ranker)];
        match ranked.iter().find(|s| s.id == f.goal) {
            Some(s) => rank::Scored { why, ..s.clone() },
            None => rank::Scored {
                id: f.goal,
                score: 1.0,
                label: 1.0,
                why,
                base: 1.0,
                of_kind: true,
                checks: scene.verdicts(f.goal).into_iter().map(|v| v.check).collect(),
                shortfall: 0.0,
            },
        }
    });
    let chosen = if let Some(f) = &forced_scored {
        f
    } else {
        let (chosen, warning) =
            choose(graph, &ranked, best, &parsed, |id| planner.path_distance(graph, id, options));
        warnings.extend(warning);
        chosen
    };
    if let Some(f) = &forced {
        for c in chosen.checks.iter().filter(|c| !c.met) {
            warnings.push(format!(
                "{}'s goal #{} does not meet {:?}: {}",
                f.ranker, chosen.id.0, c.constraint, c.detail
            ));
        }
    }
    if forced.is_none() && chosen.label < rank::MATCH && parsed.function_kinds.is_empty() {
        warnings.push(format!("no object's label matches {:?} well; the best guess is kept", parsed.object));
    }
    if forced.is_none() && chosen.base <= 0.0 {
        // Name what matched nothing: the object phrase ("tv"), not the question around it.
        let named = parsed.function.is_some() || !parsed.object.is_empty();
        let what = if named { parsed.subject() } else { query.to_string() };
        return Err(QueryError::NoGoal(what));
    }
    let goal_node = graph.object(chosen.id).ok_or_else(|| QueryError::NoGoal(query.to_string()))?;
    // The goal's storey: planned from the pose there, over the stairs from another storey.
    let (nav, notes) = planner.storey(floors::object_storey(graph, chosen.id));
    warnings.extend(notes.iter().cloned());
    let c = goal_node.centroid();
    let goal = Goal {
        kind: GoalKind::Object,
        id: chosen.id.0,
        label: goal_node.label().to_string(),
        room: scene.room_name(chosen.id),
        centroid: [c.x, c.y, c.z],
        score: chosen.score,
        why: chosen.why.clone(),
    };

    // Target: a free cell within reach of the goal's box, seeing the goal; the nearest by path with a
    // pose, the nearest to the goal without.
    let mut target = None;
    let mut path = Vec::new();
    let mut path_length_m = None;
    let mut rooms_on_path = Vec::new();
    let planar = nav::planar;
    if let (Some(m), Some(pl)) = (&nav.free, &nav.plane) {
        if let Some(gc) = m.cell_of(&c) {
            let reach = (nav::object_radius(goal_node) + options.target_max_m) / m.resolution_m;
            let k = reach.ceil() as i64;
            // Objects whose top is below the goal's bottom do not hide it (a cabinet under a TV).
            let (gb, _) = pl.vertical_span(goal_node);
            let low: Vec<[f64; 4]> = graph
                .objects()
                .filter(|(id, o)| *id != chosen.id && pl.vertical_span(o).1 <= gb + 0.05)
                .map(|(_, o)| pl.footprint(o))
                .collect();
            let goal_rect = pl.footprint(goal_node);
            let goal_points: Vec<[f64; 2]> = {
                let pts = &goal_node.cloud().points;
                let step = (pts.len() / 400).max(1);
                let v: Vec<[f64; 2]> = pts.iter().step_by(step).map(|p| pl.xy(&p.cast::<f64>())).collect();
                if v.is_empty() { vec![pl.xy(&c)] } else { v }
            };
            let mut best_cell: Option<(f64, (usize, usize), f64, f64)> = None;
            for (cell, _) in m.cells_around(gc, k) {
                if m.get(cell) != Cell::Free {
                    continue;
                }
                let q = pl.cell_xy(cell);
                let to_goal = goal_points.iter().map(|g| planar(*g, q)).fold(f64::INFINITY, f64::min);
                // The line ends where it reaches the goal or what it rests on (the counter under a
                // sink, the shelf board under a box): the last `SUPPORT_MARGIN_M`.
                let is_goal = |c| {
                    nav::distance_to_rect(&goal_rect, pl.cell_xy(c))
                        <= nav::SUPPORT_MARGIN_M.max(m.resolution_m)
                };
                let is_low = |c| {
                    let q = pl.cell_xy(c);
                    low.iter().any(|r| nav::distance_to_rect(r, q) <= m.resolution_m)
                };
                if to_goal > options.target_max_m || !m.line_of_sight_over(cell, gc, is_goal, is_low) {
                    continue;
                }
                // Near the goal matters more than a short path: a metre of path buys half a metre
                // of closeness.
                let path = match &nav.reached {
                    Some(r) => match r.get(&cell) {
                        Some(&(_, d)) => d,
                        None => continue,
                    },
                    None => 0.0,
                };
                let cost = path + nav::CLOSENESS_WEIGHT * to_goal;
                if best_cell.is_none_or(|(bc, _, _, _)| cost < bc) {
                    best_cell = Some((cost, cell, to_goal, path));
                }
            }
            match best_cell {
                Some((_, cell, to_goal, cost)) => {
                    let p = m.centre_of(cell);
                    let yaw = {
                        let (a, b) = (pl.cell_xy(cell), pl.cell_xy(gc));
                        (b[1] - a[1]).atan2(b[0] - a[0]).to_degrees()
                    };
                    target =
                        Some(Target { position: [p.x, p.y, p.z], yaw_deg: yaw, distance_to_goal_m: to_goal });
                    if nav.reached.is_some() {
                        path_length_m = Some(cost + nav.start_offset_m);
                        path = nav.path_to(cell);
                        rooms_on_path = region::rooms_on_path(&scene.areas, graph, &path, m.resolution_m);
                    }
                }
                None => warnings.push(format!(
                    "no free cell within {:.1} m of the goal sees it{}",
                    options.target_max_m,
                    if nav.reached.is_some() { " and is reachable from the pose" } else { "" }
                )),
            }
        } else {
            warnings.push("the goal lies outside the map".into());
        }
    } else {
        warnings.push(NO_MAP.into());
    }

    // The pruned set: related to the goal, named in the query, near the goal; within the path budget.
    let mut candidates: Vec<(f64, ObjectId, String)> = Vec::new();
    if let Some(f) = &forced {
        for (k, (id, reason)) in f.relevant.iter().enumerate() {
            candidates.push((100.0 - k as f64, *id, format!("{}: {reason}", f.ranker)));
        }
    }
    for (key, rel) in graph.relations() {
        let other = if key.0 == chosen.id {
            key.1
        } else if key.1 == chosen.id {
            key.0
        } else {
            continue;
        };
        let preds: Vec<&str> = rel.predicates().map(|(p, _)| p).collect();
        candidates.push((3.0, other, format!("related to the goal ({})", preds.join(", "))));
    }
    for (id, phrase) in scene.anchors() {
        if id != chosen.id {
            let near = graph.object(id).map_or(0.0, |o| -o.bbox().distance_to_box(goal_node.bbox()) / 100.0);
            candidates.push((2.5 + near, id, format!("named in the query ({phrase})")));
        }
    }
    for (id, o) in graph.objects() {
        if id == chosen.id {
            continue;
        }
        let d = o.bbox().distance_to_box(goal_node.bbox());
        if d <= options.neighbour_m {
            candidates.push((1.0 + (options.neighbour_m - d), id, format!("{d:.2} m from the goal")));
        }
    }
    let kept = keep(graph, &planner, candidates, options);
    let relations = relations_among(graph, chosen.id.0, &kept);
    let (floors_on_path, stairs_on_path) =
        if path.is_empty() { Default::default() } else { nav.floors_on_path() };
    Ok(QueryResult {
        query: query.to_string(),
        ranker: forced.as_ref().map_or_else(|| "offline".to_string(), |f| f.ranker.clone()),
        goal,
        target,
        path_length_m,
        path,
        rooms_on_path,
        floors_on_path,
        stairs_on_path,
        kept,
        relations,
        constraints: chosen.checks.clone(),
        prompt_tokens: 0,
        vlm: None,
        warnings,
    })
}

/// The warning of a query without a map.
pub(crate) const NO_MAP: &str = "no map: no navigation target or path (a build writes map.yaml once it sees a \
     floor; its run_report.json says why it did not)";

/// The graph's room types.
pub(crate) fn room_types(graph: &SceneGraph) -> Vec<String> {
    graph.rooms().map(|(_, r)| r.room_type.clone()).collect()
}

/// The goal among the ranked objects: of the objects of the kind asked for (the best match's tier,
/// [`rank::kind_floor`], those naming the phrase's kind, those serving the function asked for; the
/// best guess when none matches), the best that meets every constraint; "nearest", or a function,
/// the one with the shortest path. When none meets them all, the best partial match (fewest unmet,
/// least short of them, best score), with a warning naming what it does not meet (and an object of
/// a kindred kind that does, if any).
fn choose<'a>(
    graph: &SceneGraph,
    ranked: &'a [rank::Scored],
    best: &'a rank::Scored,
    parsed: &parse::ParsedQuery,
    path_distance: impl Fn(ObjectId) -> Option<f64>,
) -> (&'a rank::Scored, Option<String>) {
    // The kind asked for: the objects whose label matches, of the best match's tier or naming its
    // kind ([`rank::kind_floor`], [`rank::Scored::of_kind`]): "the nearest armchair" is no dining
    // chair, and a floor lamp meeting "the table lamp, not the one in the bedroom" is only a hint.
    let floor = rank::kind_floor(ranked.iter().map(|s| s.label));
    let matching: Vec<&rank::Scored> = ranked.iter().filter(|s| s.label >= rank::MATCH).collect();
    // Where some object names the kind itself, another kind of its head ("bedside lamp" for "floor
    // lamp") is not of it, however close its label.
    let named = matching.iter().any(|s| s.of_kind);
    let another = |id: ObjectId| graph.object(id).is_some_and(|o| rank::of_another_kind(&parsed.object, o));
    let kind: Vec<&rank::Scored> = matching
        .iter()
        .copied()
        .filter(|s| s.of_kind || (s.label >= floor && !(named && another(s.id))))
        .collect();
    let nearest_of = |set: &[&'a rank::Scored]| -> Option<&'a rank::Scored> {
        let first = *set.first()?;
        // A function ("where can I sit?") is served by any of its kinds: the nearest, with a pose.
        if !(parsed.nearest || parsed.function.is_some()) {
            return Some(first);
        }
        let nearest = set
            .iter()
            .filter_map(|s| path_distance(s.id).map(|d| (d, *s)))
            .min_by(|a, b| a.0.total_cmp(&b.0))
            .map_or(first, |(_, s)| s);
        Some(nearest)
    };
    if parsed.constraints.is_empty() {
        return (nearest_of(&kind).unwrap_or(best), None);
    }
    let pool = if kind.is_empty() { vec![best] } else { kind };
    let satisfying: Vec<&rank::Scored> = pool.iter().copied().filter(|s| s.unmet() == 0).collect();
    if let Some(chosen) = nearest_of(&satisfying) {
        return (chosen, None);
    }
    let partial = pool
        .iter()
        .copied()
        .min_by(|a, b| {
            a.unmet()
                .cmp(&b.unmet())
                .then(a.shortfall.total_cmp(&b.shortfall))
                .then(b.score.total_cmp(&a.score))
                .then(a.id.cmp(&b.id))
        })
        .unwrap_or(best);
    let label_of = |id: ObjectId| graph.object(id).map(|o| o.label().to_string()).unwrap_or_default();
    let kindred = matching
        .iter()
        .find(|s| s.unmet() == 0)
        .map(|s| format!("; #{} {:?}, of a kindred kind, meets it", s.id.0, label_of(s.id)))
        .unwrap_or_default();
    let asked: Vec<String> = partial.checks.iter().map(|c| c.constraint.clone()).collect();
    let unmet: Vec<&str> = partial.checks.iter().filter(|c| !c.met).map(|c| c.detail.as_str()).collect();
    let warning = format!(
        "nothing meets \"{} {}\"; the best partial match is #{} {:?} ({}){kindred}",
        parsed.subject(),
        asked.join(" and "),
        partial.id.0,
        label_of(partial.id),
        unmet.join("; ")
    );
    (partial, Some(warning))
}

/// The kept set from scored candidates: best first, each once, at most `max_kept`, within the path
/// budget of the pose (with a pose and a map; over the stairs for an object on another storey).
pub(crate) fn keep(
    graph: &SceneGraph,
    planner: &floors::Planner<'_>,
    mut candidates: Vec<(f64, ObjectId, String)>,
    options: &QueryOptions,
) -> Vec<Kept> {
    candidates.sort_by(|a, b| b.0.total_cmp(&a.0).then(a.1.cmp(&b.1)));
    let mut kept: Vec<Kept> = Vec::new();
    for (_, id, reason) in candidates {
        if kept.len() >= options.max_kept || kept.iter().any(|k| k.id == id.0) {
            continue;
        }
        let nav = planner.object_nav(id);
        let d = nav.path_distance(graph, id, options);
        if nav.reached.is_some() && !d.is_some_and(|d| d <= options.path_budget_m) {
            continue;
        }
        let Some(o) = graph.object(id) else { continue };
        kept.push(Kept { id: id.0, label: o.label().to_string(), reason, path_distance_m: d });
    }
    kept
}

/// The relations among the goal object (if any) and the kept objects, contradicted ones left out.
pub(crate) fn relations_among(graph: &SceneGraph, goal: u32, kept: &[Kept]) -> Vec<KeptRelation> {
    let ids: Vec<u32> = std::iter::once(goal).chain(kept.iter().map(|k| k.id)).collect();
    let mut relations = Vec::new();
    for ((s, o), rel) in graph.relations() {
        if ids.contains(&s.0) && ids.contains(&o.0) {
            for (p, sup) in rel.predicates() {
                if sup.status != zing3d_graph::CheckStatus::Contradicted {
                    relations.push(KeptRelation { subject: s.0, predicate: p.to_string(), object: o.0 });
                }
            }
        }
    }
    relations
}

#[cfg(test)]
mod tests {
    use super::*;

    use zing3d_geometry::Aabb;
    use zing3d_graph::{GraphConfig, ObjectGeometry, ObjectNode, RoomNode, RoomRegion};

    /// A living room (x 0-5 m) and a kitchen (x 5-10 m), each 4 m deep, as regions.
    fn flat() -> (SceneGraph, zing3d_graph::RoomId, zing3d_graph::RoomId) {
        let mut g = SceneGraph::new(GraphConfig::default()).expect("graph");
        let rect = |x0: f64, x1: f64| {
            let p = |x, y| Point3::new(x, y, 0.0);
            RoomRegion {
                polygon_in_world: vec![p(x0, 0.0), p(x1, 0.0), p(x1, 4.0), p(x0, 4.0)],
                area_m2: 20.0,
            }
        };
        let mut lounge = RoomNode::new("living room");
        lounge.region = Some(rect(0.0, 5.0));
        let mut kitchen = RoomNode::new("kitchen");
        kitchen.region = Some(rect(5.0, 10.0));
        let mut bedroom = RoomNode::new("bedroom");
        bedroom.region = Some(rect(10.0, 14.0));
        let (l, k) = (g.insert_room(lounge), g.insert_room(kitchen));
        g.insert_room(bedroom);
        (g, l, k)
    }

    fn put(g: &mut SceneGraph, label: &str, x: f64, y: f64, size: [f64; 3]) -> ObjectId {
        let b = Aabb::new(Point3::new(x, y, 0.0), Point3::new(x + size[0], y + size[1], size[2]));
        g.insert_object(ObjectNode::new(label, ObjectGeometry::from_aabb(b)))
    }

    fn ask(g: &SceneGraph, q: &str) -> QueryResult {
        answer(g, None, q, None, &QueryOptions::default()).unwrap_or_else(|e| panic!("{q}: {e}"))
    }

    /// The warnings that say no object meets the query's constraints.
    fn unmet(r: &QueryResult) -> Vec<&String> {
        r.warnings.iter().filter(|w| w.contains("best partial match")).collect()
    }

    #[test]
    fn objects_marked_removed_are_neither_goals_nor_neighbours_and_the_answer_says_so() {
        let (mut g, _, _) = flat();
        let gone = put(&mut g, "armchair", 0.5, 0.5, [0.8, 0.8, 0.9]);
        let here = put(&mut g, "armchair", 3.5, 2.5, [0.8, 0.8, 0.9]);
        put(&mut g, "sofa", 0.5, 2.0, [2.0, 0.9, 0.8]);
        // Without removals the nearer armchair to the sofa is chosen.
        assert_eq!(ask(&g, "the armchair next to the sofa").goal.id, gone.0);
        g.object_mut(gone).expect("x").removed =
            Some(zing3d_graph::Sighting { visit: 2, frame_index: 4, timestamp_s: None });
        let r = ask(&g, "the armchair next to the sofa");
        assert_eq!(r.goal.id, here.0);
        assert!(r.kept.iter().all(|o| o.id != gone.0), "{:?}", r.kept);
        let said = r.warnings.iter().find(|w| w.contains("marked removed")).expect("a warning");
        assert!(said.contains(&format!("#{} \"armchair\"", gone.0)), "{said}");
        // The only armchair gone: no armchair, and the error is the usual one.
        g.object_mut(here).expect("x").removed = g.object(gone).expect("x").removed;
        assert!(answer(&g, None, "go to the armchair", None, &QueryOptions::default()).is_err());
    }

    #[test]
    fn the_plant_next_to_the_sofa_is_the_one_next_to_it_or_a_warning() {
        // Issue 25: "the plant next to the sofa" returned a plant 4.2 m from the sofa, with no warning.
        let (mut g, _, _) = flat();
        put(&mut g, "sofa", 0.5, 0.5, [2.0, 0.9, 0.8]);
        let far = put(&mut g, "plant", 6.7, 0.5, [0.4, 0.4, 1.0]);
        let r = ask(&g, "the plant next to the sofa");
        println!("{}", r.summary());
        assert_eq!(r.goal.id, far.0);
        let w = unmet(&r);
        assert!(w.len() == 1 && w[0].contains("4.20 m") && w[0].contains(&format!("#{}", far.0)), "{w:?}");
        assert!(r.constraints.len() == 1 && !r.constraints[0].met, "{:?}", r.constraints);
        let near = put(&mut g, "plant", 2.8, 0.5, [0.4, 0.4, 1.0]);
        let r = ask(&g, "the plant next to the sofa");
        assert_eq!(r.goal.id, near.0, "{}", r.summary());
        assert!(unmet(&r).is_empty() && r.constraints[0].met, "{}", r.summary());
        // The far one is what "away from the sofa" asks for.
        assert_eq!(ask(&g, "a plant away from the sofa").goal.id, far.0);
    }

    #[test]
    fn the_tv_in_the_kitchen_is_in_the_kitchen_or_a_warning() {
        // Issue 25: "go near the tv in the kitchen" returned the living-room TV, with no warning.
        let (mut g, lounge, kitchen) = flat();
        let tv = put(&mut g, "tv", 1.0, 3.5, [1.0, 0.2, 1.2]);
        // The graph's placement says kitchen; the living room's region holds it.
        g.set_object_room(tv, Some(kitchen)).expect("room");
        let r = ask(&g, "go near the tv in the kitchen");
        assert_eq!(r.goal.id, tv.0);
        assert_eq!(r.goal.room.as_deref(), Some("living room"));
        let w = unmet(&r);
        assert!(w.len() == 1 && w[0].contains("in the kitchen") && w[0].contains("living room"), "{w:?}");
        let kitchen_tv = put(&mut g, "television", 7.0, 3.5, [1.0, 0.2, 1.2]);
        g.set_object_room(kitchen_tv, Some(lounge)).expect("room");
        let r = ask(&g, "go near the tv in the kitchen");
        assert_eq!(r.goal.id, kitchen_tv.0, "{}", r.summary());
        assert!(unmet(&r).is_empty(), "{:?}", r.warnings);
        // A room the graph lacks: the TV, and a warning naming it.
        let r = ask(&g, "the tv in the garage");
        assert!(unmet(&r).iter().any(|w| w.contains("has no garage")), "{:?}", r.warnings);
    }

    #[test]
    fn question_and_function_forms_find_what_serves_them() {
        // Issue 25: "where can I sit?" failed with no object matching "where can I sit".
        let (mut g, _, _) = flat();
        let chair = put(&mut g, "dining chair", 6.0, 1.0, [0.5, 0.5, 0.9]);
        let bed = put(&mut g, "double bed", 11.0, 1.0, [2.0, 1.6, 0.6]);
        let stove = put(&mut g, "stove", 9.0, 3.0, [0.6, 0.6, 0.9]);
        let sink = put(&mut g, "kitchen sink", 8.0, 3.4, [0.6, 0.5, 0.9]);
        let fridge = put(&mut g, "fridge", 5.2, 3.2, [0.7, 0.7, 1.8]);
        let lamp_bed = put(&mut g, "lamp", 13.0, 3.0, [0.3, 0.3, 0.5]);
        let lamp = put(&mut g, "floor lamp", 0.3, 3.3, [0.3, 0.3, 1.6]);
        for (q, want) in [
            ("where can I sit?", chair),
            ("Where can I sleep", bed),
            ("I want to cook dinner", stove),
            ("i'd like to wash my hands", sink),
            ("is there a refrigerator?", fridge),
            ("find me a bed", bed),
            ("where's the fridge", fridge),
            ("the lamp, not the one in the bedroom", lamp),
            ("the lamp in the bedroom", lamp_bed),
            ("where can I sit in the kitchen", chair),
        ] {
            let r = ask(&g, q);
            assert_eq!(r.goal.id, want.0, "{q}: {}", r.summary());
            assert!(unmet(&r).is_empty(), "{q}: {:?}", r.warnings);
        }
        // Nothing to sit on in the bedroom: the chair, with a warning.
        let r = ask(&g, "where can I sit in the bedroom");
        println!("{}", r.summary());
        assert_eq!(r.goal.id, chair.0);
        let w = unmet(&r);
        assert!(w.len() == 1 && w[0].contains("a place to sit"), "{w:?}");
        // The table lamps are all in the bedroom: a floor lamp is no table lamp, only a hint.
        let table_lamp = put(&mut g, "table lamp", 12.5, 3.0, [0.3, 0.3, 0.5]);
        let r = ask(&g, "the table lamp, not the one in the bedroom");
        assert_eq!(r.goal.id, table_lamp.0, "{}", r.summary());
        let w = unmet(&r);
        assert!(
            w.len() == 1 && w[0].contains(&format!("#{} \"floor lamp\", of a kindred kind", lamp.0)),
            "{w:?}"
        );
        // Every bed is in the bedroom: the bed, with a warning.
        let r = ask(&g, "a bed, not the one in the bedroom");
        println!("{}", r.summary());
        assert_eq!(r.goal.id, bed.0);
        assert!(unmet(&r).len() == 1 && !r.constraints[0].met, "{:?}", r.warnings);
    }

    #[test]
    fn a_nan_robot_radius_is_refused() {
        let graph = zing3d_graph::SceneGraph::new(zing3d_graph::GraphConfig::default()).expect("graph");
        for (radius, target) in [
            (f64::NAN, 1.0),
            (-0.1, 1.0),
            (0.2, f64::NAN),
            (0.2, 0.0),
            (f64::INFINITY, 1.0),
            (1e9, 1.0),
            (0.2, 1e9),
        ] {
            let options =
                QueryOptions { robot_radius_m: radius, target_max_m: target, ..QueryOptions::default() };
            let err = answer(&graph, None, "go near the sofa", None, &options).expect_err("refused");
            assert!(
                matches!(err, QueryError::InvalidArgument(ref m) if m.contains("robot_radius_m")),
                "{err}"
            );
        }
    }
}
