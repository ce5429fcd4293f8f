//! Task-guided queries over a zing3d scene graph (the paper's Section III-E): the goal a navigation
//! query means, the few objects relevant to it, and a reachable place to go to.
//!
//! # Concepts
//! - [`rank`]: the offline goal ranker (labels, synonyms, descriptions, colours, rooms, relations,
//!   functions); the default with no VLM, and the fallback when a VLM call fails.
//! - [`map`]: the 2D traversability map of the explored space ([`OccupancyMap`], ROS `map_server`
//!   files) and path distances on it: an object behind a wall is not near.
//! - [`vlm`]: the goal chosen by a VLM from a compact text of the graph (candidates pre-selected by the
//!   ranker to keep the prompt small), falling back to the ranker when the call or its answer fails.
//! - [`answer`]: the whole query: goal, navigation target (a free cell with the robot's clearance from
//!   which the goal is visible, within `target_max_m` of it), path length from the pose, the pruned
//!   set of at most `max_kept` other objects with the reason each was kept, their relations, and the
//!   rooms the path passes through.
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

mod error;
pub mod map;
pub mod rank;
pub mod vlm;

use serde::{Deserialize, Serialize};
use zing3d_geometry::nalgebra::Point3;
use zing3d_graph::{ObjectId, SceneGraph};

pub use error::{QueryError, Result};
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

/// The goal object.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Goal {
    /// Its id.
    pub id: u32,
    /// Its label.
    pub label: String,
    /// Its room's name.
    pub room: Option<String>,
    /// Its centroid, world frame.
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
    /// Rooms the path passes through, in order.
    pub rooms_on_path: Vec<String>,
    /// Objects kept besides the goal (at most `max_kept`).
    pub kept: Vec<Kept>,
    /// Relations among the goal and the kept objects.
    pub relations: Vec<KeptRelation>,
    /// Prompt tokens spent choosing the goal (0 offline).
    pub prompt_tokens: u64,
    /// The VLM call that chose the goal, for accounting (none offline).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub vlm: Option<VlmUsage>,
    /// What was doubtful.
    pub warnings: Vec<String>,
}

impl QueryResult {
    /// A few lines for people.
    pub fn summary(&self) -> String {
        let mut s = format!(
            "goal: #{} {:?}{} (score {:.2}: {})\n",
            self.goal.id,
            self.goal.label,
            self.goal.room.as_ref().map(|r| format!(" in {r}")).unwrap_or_default(),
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
        for w in &self.warnings {
            s += &format!("warning: {w}\n");
        }
        s
    }
}

/// Answers a query with the offline ranker: goal, target, path, pruned set.
pub fn answer(
    graph: &SceneGraph,
    map: Option<&OccupancyMap>,
    query: &str,
    pose: Option<&Point3<f64>>,
    options: &QueryOptions,
) -> Result<QueryResult> {
    answer_inner(graph, map, query, pose, options, None)
}

/// A goal and relevant objects chosen elsewhere (by a VLM), with the chooser's name.
pub(crate) struct Chosen {
    pub(crate) goal: ObjectId,
    pub(crate) relevant: Vec<(ObjectId, String)>,
    pub(crate) ranker: String,
}

pub(crate) fn answer_inner(
    graph: &SceneGraph,
    map: Option<&OccupancyMap>,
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
    let room_types: Vec<String> = graph.rooms().map(|(_, r)| r.room_type.clone()).collect();
    let parsed = rank::parse(query, &room_types);
    let ranked = rank::rank(graph, &parsed);
    let mut warnings = Vec::new();
    let free = map.map(|m| m.inflated(options.robot_radius_m));
    // The floor under a camera is rarely seen by it: the path starts at the free cell nearest the pose.
    let mut start_offset_m = 0.0;
    let plane = free.as_ref().map(Plane::new);
    let planar = |a: [f64; 2], b: [f64; 2]| (a[0] - b[0]).hypot(a[1] - b[1]);
    let start = match (&free, &plane, pose) {
        (Some(m), Some(pl), Some(p)) => {
            let c = m
                .nearest_free(m.nearest_cell(p), options.start_search_m)
                .filter(|c| planar(pl.cell_xy(*c), pl.xy(p)) <= options.start_search_m);
            match c {
                None => warnings.push(format!(
                    "no free cell of the map within {:.1} m of the pose: no path",
                    options.start_search_m
                )),
                Some(c) => {
                    start_offset_m = planar(pl.cell_xy(c), pl.xy(p));
                    if start_offset_m > m.resolution_m {
                        warnings.push(format!(
                            "the path starts at the free cell {start_offset_m:.2} m from the pose"
                        ));
                    }
                }
            }
            c
        }
        _ => None,
    };
    let reached = match (&free, start) {
        (Some(m), Some(s)) => Some(m.distances_through(s, options.allow_unknown)),
        _ => None,
    };
    // Path distance from the pose to an object: to the nearest reached cell within reach of its box.
    let path_distance = |id: ObjectId| -> Option<f64> {
        let (m, r) = (free.as_ref()?, reached.as_ref()?);
        let o = graph.object(id)?;
        let c = m.cell_of(&o.centroid())?;
        let reach = (object_radius(o) + options.target_max_m) / m.resolution_m;
        let k = reach.ceil() as i64;
        let mut best: Option<f64> = None;
        for (cell, d2) in m.cells_around(c, k) {
            if (d2 as f64) <= reach * reach
                && let Some(&(_, d)) = r.get(&cell)
            {
                best = Some(best.map_or(d, |b: f64| b.min(d)));
            }
        }
        best
    };
    let best = ranked.first().ok_or_else(|| QueryError::NoGoal(query.to_string()))?;
    let matching: Vec<&rank::Scored> = ranked.iter().filter(|s| s.label >= rank::MATCH).collect();
    let forced_scored = forced.as_ref().map(|f| match ranked.iter().find(|s| s.id == f.goal) {
        Some(s) => rank::Scored { why: vec![format!("chosen by {}", f.ranker)], ..s.clone() },
        None => {
            rank::Scored { id: f.goal, score: 1.0, label: 1.0, why: vec![format!("chosen by {}", f.ranker)] }
        }
    });
    let chosen = if let Some(f) = &forced_scored {
        f
    } else if parsed.nearest && reached.is_some() && !matching.is_empty() {
        matching
            .iter()
            .filter_map(|s| path_distance(s.id).map(|d| (d, *s)))
            .min_by(|a, b| a.0.total_cmp(&b.0))
            .map_or(best, |(_, s)| s)
    } else {
        best
    };
    if forced.is_none() && chosen.label < rank::MATCH && parsed.function_kinds.is_empty() {
        warnings.push(format!("no object's label matches {:?} well; the best guess is kept", parsed.object));
    }
    if forced.is_none() && chosen.score <= 0.0 {
        return Err(QueryError::NoGoal(query.to_string()));
    }
    let goal_node = graph.object(chosen.id).ok_or_else(|| QueryError::NoGoal(query.to_string()))?;
    let room_name =
        |id: ObjectId| graph.object(id).and_then(|o| o.room()).and_then(|r| graph.room(r)).map(|r| r.name());
    let c = goal_node.centroid();
    let goal = Goal {
        id: chosen.id.0,
        label: goal_node.label().to_string(),
        room: room_name(chosen.id),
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
    if let (Some(m), Some(pl)) = (&free, &plane) {
        if let Some(gc) = m.cell_of(&c) {
            let reach = (object_radius(goal_node) + options.target_max_m) / m.resolution_m;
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
                let is_goal =
                    |c| distance_to_rect(&goal_rect, pl.cell_xy(c)) <= SUPPORT_MARGIN_M.max(m.resolution_m);
                let is_low = |c| {
                    let q = pl.cell_xy(c);
                    low.iter().any(|r| distance_to_rect(r, q) <= m.resolution_m)
                };
                if to_goal > options.target_max_m || !m.line_of_sight_over(cell, gc, is_goal, is_low) {
                    continue;
                }
                // Near the goal matters more than a short path: a metre of path buys half a metre
                // of closeness.
                let path = match &reached {
                    Some(r) => match r.get(&cell) {
                        Some(&(_, d)) => d,
                        None => continue,
                    },
                    None => 0.0,
                };
                let cost = path + CLOSENESS_WEIGHT * to_goal;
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
                    if let Some(r) = &reached {
                        path_length_m = Some(cost + start_offset_m);
                        let cells = OccupancyMap::path_to(r, cell);
                        path = cells.iter().map(|c| m.centre_of(*c)).map(|p| [p.x, p.y, p.z]).collect();
                        for p in &path {
                            let pt = Point3::new(p[0], p[1], p[2]);
                            if let Some((_, room)) = graph.rooms().find(|(_, r)| {
                                r.extent.is_some_and(|e| e.inflated(0.05).distance_to_point(&pt) <= 0.3)
                            }) {
                                let name = room.name();
                                if rooms_on_path.last() != Some(&name) {
                                    rooms_on_path.push(name);
                                }
                            }
                        }
                    }
                }
                None => warnings.push(format!(
                    "no free cell within {:.1} m of the goal sees it{}",
                    options.target_max_m,
                    if reached.is_some() { " and is reachable from the pose" } else { "" }
                )),
            }
        } else {
            warnings.push("the goal lies outside the map".into());
        }
    } else {
        warnings.push(
            "no map: no navigation target or path (a build writes map.yaml once it sees a floor; \
             its run_report.json says why it did not)"
                .into(),
        );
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
    if let Some((anchor, rel)) = &parsed.anchor {
        for s in rank::rank(graph, &rank::ParsedQuery { object: anchor.clone(), ..Default::default() }) {
            if s.label >= rank::MATCH && s.id != chosen.id {
                candidates.push((2.5 + s.score, s.id, format!("named in the query ({rel} {anchor})")));
            }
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
    candidates.sort_by(|a, b| b.0.total_cmp(&a.0).then(a.1.cmp(&b.1)));
    let mut kept: Vec<Kept> = Vec::new();
    for (_, id, reason) in candidates {
        if kept.len() >= options.max_kept || kept.iter().any(|k| k.id == id.0) {
            continue;
        }
        let d = path_distance(id);
        if reached.is_some() {
            match d {
                Some(d) if d <= options.path_budget_m => {}
                Some(_) => continue,
                None => continue,
            }
        }
        let Some(o) = graph.object(id) else { continue };
        kept.push(Kept { id: id.0, label: o.label().to_string(), reason, path_distance_m: d });
    }
    let ids: Vec<u32> = std::iter::once(chosen.id.0).chain(kept.iter().map(|k| k.id)).collect();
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
    Ok(QueryResult {
        query: query.to_string(),
        ranker: forced.as_ref().map_or_else(|| "offline".to_string(), |f| f.ranker.clone()),
        goal,
        target,
        path_length_m,
        path,
        rooms_on_path,
        kept,
        relations,
        prompt_tokens: 0,
        vlm: None,
        warnings,
    })
}

/// A line of sight to the goal ends this close to its box, metres: what stands there is what the goal
/// rests on or leans against, seen over from a robot's height.
const SUPPORT_MARGIN_M: f64 = 0.3;

/// Weight of the distance to the goal against path length when choosing the target.
const CLOSENESS_WEIGHT: f64 = 2.0;

/// The map's horizontal frame, with its rotation computed once per query.
struct Plane {
    gravity_from_world: zing3d_geometry::nalgebra::Rotation3<f64>,
    origin: [f64; 2],
    resolution_m: f64,
}

impl Plane {
    fn new(m: &OccupancyMap) -> Self {
        Self { gravity_from_world: m.gravity_from_world(), origin: m.origin, resolution_m: m.resolution_m }
    }

    fn map_frame(&self, p: &Point3<f64>) -> zing3d_geometry::nalgebra::Vector3<f64> {
        self.gravity_from_world * p.coords
    }

    fn xy(&self, p: &Point3<f64>) -> [f64; 2] {
        let g = self.map_frame(p);
        [g.x, g.y]
    }

    /// The centre of a cell, map frame.
    fn cell_xy(&self, (i, j): (usize, usize)) -> [f64; 2] {
        [
            self.origin[0] + (i as f64 + 0.5) * self.resolution_m,
            self.origin[1] + (j as f64 + 0.5) * self.resolution_m,
        ]
    }

    /// An object's box seen from above: `[x0, y0, x1, y1]` in the map frame.
    fn footprint(&self, o: &zing3d_graph::ObjectNode) -> [f64; 4] {
        let b = o.bbox();
        let mut r = [f64::INFINITY, f64::INFINITY, f64::NEG_INFINITY, f64::NEG_INFINITY];
        for x in [b.min.x, b.max.x] {
            for y in [b.min.y, b.max.y] {
                for z in [b.min.z, b.max.z] {
                    let [u, v] = self.xy(&Point3::new(x, y, z));
                    r = [r[0].min(u), r[1].min(v), r[2].max(u), r[3].max(v)];
                }
            }
        }
        r
    }

    /// The low and high heights of an object: the 5th and 95th percentiles of its points (bleed onto a
    /// taller neighbour does not raise a table), its box corners without a cloud.
    fn vertical_span(&self, o: &zing3d_graph::ObjectNode) -> (f64, f64) {
        let pts = &o.cloud().points;
        if pts.len() >= 20 {
            let step = (pts.len() / 500).max(1);
            let mut h: Vec<f64> =
                pts.iter().step_by(step).map(|p| self.map_frame(&p.cast::<f64>()).z).collect();
            h.sort_by(f64::total_cmp);
            let at = |q: f64| h[((h.len() - 1) as f64 * q).round() as usize];
            return (at(0.05), at(0.95));
        }
        let b = o.bbox();
        let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
        for x in [b.min.x, b.max.x] {
            for y in [b.min.y, b.max.y] {
                for z in [b.min.z, b.max.z] {
                    let h = self.map_frame(&Point3::new(x, y, z)).z;
                    lo = lo.min(h);
                    hi = hi.max(h);
                }
            }
        }
        (lo, hi)
    }
}

/// Distance from a point to a rectangle `[x0, y0, x1, y1]` (0 inside).
fn distance_to_rect(r: &[f64; 4], q: [f64; 2]) -> f64 {
    let dx = (r[0] - q[0]).max(0.0).max(q[0] - r[2]);
    let dy = (r[1] - q[1]).max(0.0).max(q[1] - r[3]);
    dx.hypot(dy)
}

/// Half the object's box diagonal, metres.
fn object_radius(o: &zing3d_graph::ObjectNode) -> f64 {
    let e = o.bbox().extent();
    0.5 * (e.x * e.x + e.y * e.y + e.z * e.z).sqrt()
}

#[cfg(test)]
mod tests {
    use super::*;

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
