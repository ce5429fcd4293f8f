//! Rooms, doorways and storeys against the truth (`docs/eval.md`, "Rooms, doorways and floors"):
//! each room's footprint on the plane across up, polygon IoU by scanlines, the one-to-one room and
//! doorway matchings (an optimal assignment), objects in their rooms, room types and storeys.

use std::collections::BTreeMap;

use nalgebra::{Point3, Rotation3};
use serde::{Deserialize, Serialize};
use zing3d_geometry::Aabb;
use zing3d_graph::{RoomId, RoomNode, SceneGraph};
use zing3d_vocab::normalize_room_type;

use super::TruthEvalConfig;
use super::report::NodeDetail;
use crate::truth::{SceneTruth, TruthRoom};

/// Spacing of the scanlines that measure polygon areas, metres: each row's coverage is exact along
/// the row, so only edges across the rows are sampled (2 cm, the scale of a wall's thickness noise).
pub(super) const SCANLINE_STEP_M: f64 = 0.02;
/// Most scanlines one polygon IoU reads; a wider pair of polygons (over 2 km at 2 cm) is read with
/// proportionally wider rows, so a far-flung outline in a file costs bounded time.
const MAX_SCANLINES: f64 = 100_000.0;
/// Costs the assignment reads in place of non-finite ones (callers pass costs in `[0, 1]`).
const NON_FINITE_COST: f64 = 1e9;

/// A closed polygon on the plane across up: `(x, y)` of the gravity frame, metres, no repeated first
/// point. Any orientation; areas are read by the even-odd rule.
pub(super) type Footprint = Vec<[f64; 2]>;

/// A room's place across up: its footprint and the height of its floor along up, metres.
#[derive(Debug, Clone)]
struct Placed {
    footprint: Footprint,
    floor_m: f64,
}

/// An outline of world points across up: `(x, y)` of `gravity_from_world * p`, the floor at the
/// mean up coordinate. `None` when fewer than three points or any is not finite.
fn outline_of(points: impl Iterator<Item = Point3<f64>>, g_from_w: &Rotation3<f64>) -> Option<Placed> {
    let q: Vec<Point3<f64>> = points.map(|p| g_from_w * p).collect();
    let footprint: Footprint = q.iter().map(|q| [q.x, q.y]).collect();
    let floor_m = q.iter().map(|q| q.z).sum::<f64>() / q.len().max(1) as f64;
    (q.len() >= 3 && q.iter().all(|q| q.iter().all(|v| v.is_finite())))
        .then_some(Placed { footprint, floor_m })
}

/// The rectangle across up that bounds a world box (its eight corners projected; the box's own floor
/// rectangle for a world whose up is an axis), the floor at the box's lowest up coordinate.
fn rectangle_of(b: &Aabb, g_from_w: &Rotation3<f64>) -> Option<Placed> {
    let corners = b.corners().map(|p| g_from_w * p);
    let (mut lo, mut hi) = ([f64::INFINITY; 3], [f64::NEG_INFINITY; 3]);
    for q in &corners {
        for a in 0..3 {
            lo[a] = lo[a].min(q[a]);
            hi[a] = hi[a].max(q[a]);
        }
    }
    let finite = lo.iter().chain(&hi).all(|v| v.is_finite());
    (finite && hi[0] > lo[0] && hi[1] > lo[1]).then(|| Placed {
        footprint: vec![[lo[0], lo[1]], [hi[0], lo[1]], [hi[0], hi[1]], [lo[0], hi[1]]],
        floor_m: lo[2],
    })
}

/// A graph room's place: its region's outline, else (a room known only from the VLM's room types)
/// the rectangle of its extent; `None` when it has neither.
fn graph_place(room: &RoomNode, g_from_w: &Rotation3<f64>) -> Option<Placed> {
    room.region
        .as_ref()
        .and_then(|r| outline_of(r.polygon_in_world.iter().copied(), g_from_w))
        .or_else(|| room.extent.as_ref().and_then(|e| rectangle_of(e, g_from_w)))
}

/// A truth room's place: its outline, else (files written before outlines) its extent's rectangle.
fn truth_place(room: &TruthRoom, g_from_w: &Rotation3<f64>) -> Option<Placed> {
    outline_of(room.polygon_points(), g_from_w).or_else(|| rectangle_of(&room.extent(), g_from_w))
}

/// Polygon IoU of a truth unit's footprints (one room, or the rooms of an open-plan space) and a
/// graph room's; 0 when their floors are more than `storey_gap_m` apart along up (rooms on two
/// storeys do not overlap, whatever their outlines across up).
fn room_iou(unit: &[&Placed], b: &Placed, storey_gap_m: f64) -> f64 {
    if unit.is_empty() || unit.iter().any(|a| (a.floor_m - b.floor_m).abs() > storey_gap_m) {
        return 0.0;
    }
    let a: Vec<&[[f64; 2]]> = unit.iter().map(|a| a.footprint.as_slice()).collect();
    union_iou(&a, &[b.footprint.as_slice()])
}

/// The truth's rooms as units to match: each room its own, or (`join_open`) the rooms joined by
/// open-plan openings ([`crate::truth::TruthDoorway::open`]) as one; indices into `truth.rooms`, in
/// the order of their first room.
fn truth_units(truth: &SceneTruth, join_open: bool) -> Vec<Vec<usize>> {
    let n = truth.rooms.len();
    let mut unit_of: Vec<usize> = (0..n).collect();
    let index = |id: u32| truth.rooms.iter().position(|r| r.id == id);
    if join_open {
        // Union-find over the open openings.
        fn root(u: &mut [usize], mut i: usize) -> usize {
            while u[i] != i {
                u[i] = u[u[i]];
                i = u[i];
            }
            i
        }
        for d in truth.doorways.iter().filter(|d| d.open) {
            if let (Some(a), Some(b)) = (index(d.rooms[0]), index(d.rooms[1])) {
                let (ra, rb) = (root(&mut unit_of, a), root(&mut unit_of, b));
                unit_of[ra.max(rb)] = ra.min(rb);
            }
        }
        for i in 0..n {
            unit_of[i] = root(&mut unit_of, i);
        }
    }
    let mut units: Vec<Vec<usize>> = Vec::new();
    let mut slot: BTreeMap<usize, usize> = BTreeMap::new();
    for (i, u) in unit_of.iter().enumerate() {
        let k = *slot.entry(*u).or_insert_with(|| {
            units.push(Vec::new());
            units.len() - 1
        });
        units[k].push(i);
    }
    units
}

/// The stretches of the row at height `y` inside `poly` (even-odd rule), sorted, disjoint.
fn row_intervals(poly: &[[f64; 2]], y: f64, out: &mut Vec<(f64, f64)>) {
    out.clear();
    let mut xs: Vec<f64> = Vec::new();
    for (i, p) in poly.iter().enumerate() {
        let q = poly[(i + 1) % poly.len()];
        // Half-open in y, so a vertex on the row is crossed once.
        if (p[1] <= y) != (q[1] <= y) {
            xs.push(p[0] + (y - p[1]) * (q[0] - p[0]) / (q[1] - p[1]));
        }
    }
    xs.sort_by(f64::total_cmp);
    out.extend(xs.chunks_exact(2).map(|c| (c[0], c[1])));
}

fn covered(intervals: &[(f64, f64)]) -> f64 {
    intervals.iter().map(|(a, b)| b - a).sum()
}

/// Length of the overlap of two sorted lists of disjoint intervals.
fn overlap(a: &[(f64, f64)], b: &[(f64, f64)]) -> f64 {
    let (mut i, mut j, mut sum) = (0, 0, 0.0);
    while i < a.len() && j < b.len() {
        let lo = a[i].0.max(b[j].0);
        let hi = a[i].1.min(b[j].1);
        if hi > lo {
            sum += hi - lo;
        }
        if a[i].1 < b[j].1 {
            i += 1;
        } else {
            j += 1;
        }
    }
    sum
}

fn y_range(poly: &[[f64; 2]]) -> (f64, f64) {
    poly.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), p| (lo.min(p[1]), hi.max(p[1])))
}

/// Intersection over union of the areas of two polygons across up, read on scanlines
/// [`SCANLINE_STEP_M`] apart (rows at the centres of a grid of that step, each row's coverage exact):
/// general (non-convex outlines, either orientation, even-odd rule), exact for edges along rows or on
/// the grid, and identical polygons give exactly 1. 0 when the union is empty.
#[cfg(test)]
pub(super) fn polygon_iou(a: &[[f64; 2]], b: &[[f64; 2]]) -> f64 {
    union_iou(&[a], &[b])
}

/// The stretches of the row at height `y` inside any of `polys`, sorted, disjoint (overlapping
/// stretches of two polygons merged).
fn union_row_intervals(polys: &[&[[f64; 2]]], y: f64, one: &mut Vec<(f64, f64)>, out: &mut Vec<(f64, f64)>) {
    out.clear();
    for p in polys {
        row_intervals(p, y, one);
        out.extend_from_slice(one);
    }
    if polys.len() < 2 {
        return;
    }
    out.sort_by(|a, b| a.0.total_cmp(&b.0));
    let mut merged: Vec<(f64, f64)> = Vec::with_capacity(out.len());
    for &(a, b) in out.iter() {
        match merged.last_mut() {
            Some(last) if a <= last.1 => last.1 = last.1.max(b),
            _ => merged.push((a, b)),
        }
    }
    *out = merged;
}

/// [`polygon_iou`] of two unions of polygons (an open-plan space read as one room is the union of its
/// rooms' outlines).
pub(super) fn union_iou(a: &[&[[f64; 2]]], b: &[&[[f64; 2]]]) -> f64 {
    if a.is_empty() || b.is_empty() || a.iter().chain(b).any(|p| p.len() < 3) {
        return 0.0;
    }
    let range = |polys: &[&[[f64; 2]]]| {
        polys
            .iter()
            .map(|p| y_range(p))
            .fold((f64::INFINITY, f64::NEG_INFINITY), |r, q| (r.0.min(q.0), r.1.max(q.1)))
    };
    let (ya, yb) = (range(a), range(b));
    let (lo, hi) = (ya.0.min(yb.0), ya.1.max(yb.1));
    if !(hi - lo).is_finite() {
        return 0.0;
    }
    let step = SCANLINE_STEP_M.max((hi - lo) / MAX_SCANLINES);
    let (first, last) = ((lo / step).floor() as i64, (hi / step).ceil() as i64);
    let (mut ra, mut rb, mut one) = (Vec::new(), Vec::new(), Vec::new());
    let (mut area_a, mut area_b, mut inter) = (0.0, 0.0, 0.0);
    for k in first..last {
        let y = (k as f64 + 0.5) * step;
        union_row_intervals(a, y, &mut one, &mut ra);
        union_row_intervals(b, y, &mut one, &mut rb);
        area_a += covered(&ra);
        area_b += covered(&rb);
        inter += overlap(&ra, &rb);
    }
    let union = area_a + area_b - inter;
    if union > 0.0 { (inter / union).clamp(0.0, 1.0) } else { 0.0 }
}

/// The optimal assignment (Hungarian method, Kuhn-Munkres with potentials, `O(n^2 m)`): for a cost
/// matrix of `rows x cols`, the column given to each row so that every row (when `rows <= cols`) or
/// every column (otherwise) is used once and the total cost is least. `None` for a row left out.
/// Non-finite costs read as a large one. Deterministic: ties go the same way for the same matrix.
pub(super) fn min_cost_assignment(cost: &[Vec<f64>]) -> Vec<Option<usize>> {
    let n = cost.len();
    let m = cost.first().map_or(0, Vec::len);
    if n == 0 || m == 0 {
        return vec![None; n];
    }
    let at = |i: usize, j: usize| {
        let c = cost[i].get(j).copied().unwrap_or(NON_FINITE_COST);
        if c.is_finite() { c } else { NON_FINITE_COST }
    };
    if n > m {
        // Assign the columns to rows, then read it back.
        let transposed: Vec<Vec<f64>> = (0..m).map(|j| (0..n).map(|i| at(i, j)).collect()).collect();
        let mut out = vec![None; n];
        for (j, i) in min_cost_assignment(&transposed).into_iter().enumerate() {
            if let Some(i) = i {
                out[i] = Some(j);
            }
        }
        return out;
    }
    // Rows and columns from 1; column 0 and row 0 are the method's sentinels.
    let (mut u, mut v) = (vec![0.0; n + 1], vec![0.0; m + 1]);
    let (mut row_of, mut way) = (vec![0usize; m + 1], vec![0usize; m + 1]);
    for i in 1..=n {
        row_of[0] = i;
        let mut j0 = 0;
        let mut min_to = vec![f64::INFINITY; m + 1];
        let mut used = vec![false; m + 1];
        loop {
            used[j0] = true;
            let i0 = row_of[j0];
            let (mut delta, mut j1) = (f64::INFINITY, 0);
            for j in 1..=m {
                if used[j] {
                    continue;
                }
                let reduced = at(i0 - 1, j - 1) - u[i0] - v[j];
                if reduced < min_to[j] {
                    min_to[j] = reduced;
                    way[j] = j0;
                }
                if min_to[j] < delta {
                    delta = min_to[j];
                    j1 = j;
                }
            }
            if j1 == 0 {
                // Cannot happen with finite costs and n <= m; stop rather than loop.
                break;
            }
            for j in 0..=m {
                if used[j] {
                    u[row_of[j]] += delta;
                    v[j] -= delta;
                } else {
                    min_to[j] -= delta;
                }
            }
            j0 = j1;
            if row_of[j0] == 0 {
                break;
            }
        }
        while j0 != 0 {
            let j1 = way[j0];
            row_of[j0] = row_of[j1];
            j0 = j1;
        }
    }
    let mut out = vec![None; n];
    for j in 1..=m {
        if row_of[j] != 0 {
            out[row_of[j] - 1] = Some(j - 1);
        }
    }
    out
}

/// Matches within `max_m` horizontally, one-to-one: the most pairs, and among those the least total
/// distance. `a` and `b` are points across up; the result pairs indices `(i, j)` in `a` order.
pub(super) fn match_points_within(a: &[[f64; 2]], b: &[[f64; 2]], max_m: f64) -> Vec<(usize, usize)> {
    let dist = |p: &[f64; 2], q: &[f64; 2]| (p[0] - q[0]).hypot(p[1] - q[1]);
    // A pair within reach costs at most 1 / (k + 1) with k the most pairs an assignment can hold, and
    // one out of reach costs 1: one more pair within reach always lowers the total.
    let k = a.len().min(b.len()) as f64;
    let scale = if max_m > 0.0 { max_m * (k + 1.0) } else { 1.0 };
    let cost: Vec<Vec<f64>> = a
        .iter()
        .map(|p| {
            b.iter()
                .map(|q| {
                    let d = dist(p, q);
                    if d <= max_m { d / scale } else { 1.0 }
                })
                .collect()
        })
        .collect();
    min_cost_assignment(&cost)
        .into_iter()
        .enumerate()
        .filter_map(|(i, j)| j.map(|j| (i, j)))
        .filter(|&(i, j)| dist(&a[i], &b[j]) <= max_m)
        .collect()
}

/// Storeys among heights along up: sorted, a new storey where a height is more than `gap_m` above
/// the one before it.
pub(super) fn count_storeys(heights: &[f64], gap_m: f64) -> usize {
    let mut h: Vec<f64> = heights.iter().copied().filter(|x| x.is_finite()).collect();
    h.sort_by(f64::total_cmp);
    if h.is_empty() {
        return 0;
    }
    1 + h.windows(2).filter(|w| w[1] - w[0] > gap_m).count()
}

/// One truth room and the graph room matched to it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RoomDetail {
    /// Truth room id.
    pub truth: u32,
    /// Its room type.
    pub truth_room_type: String,
    /// The graph room matched to it (polygon IoU above 0 in the optimal assignment), if any.
    pub room: Option<RoomId>,
    /// That room's type.
    pub room_type: Option<String>,
    /// Polygon IoU of the two footprints (0 when unmatched).
    pub iou: f64,
    /// Whether the graph room's footprint is its region's outline (else its extent's rectangle).
    pub from_region: Option<bool>,
    /// Whether the two room types agree after `normalize_room_type` (matched rooms only; for an
    /// open-plan space read as one room, whether the graph's type is one of its rooms').
    pub type_correct: Option<bool>,
    /// The other truth rooms scored with this one as one open-plan space (ids; empty when the room
    /// was scored on its own).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub joined: Vec<u32>,
}

/// What [`score_rooms`] measures; `docs/eval.md` defines each ([`super::TruthReport`] holds them).
pub(super) struct RoomScores {
    pub(super) room_count: usize,
    pub(super) truth_room_count: usize,
    pub(super) rooms_matched: usize,
    pub(super) room_iou_median: Option<f64>,
    pub(super) room_type_precision: Option<f64>,
    pub(super) object_in_room_accuracy: Option<f64>,
    pub(super) doorway_count: usize,
    pub(super) truth_doorway_count: usize,
    pub(super) doorways_matched: usize,
    pub(super) doorway_precision: Option<f64>,
    pub(super) doorway_recall: Option<f64>,
    pub(super) doorway_rooms_correct: Option<f64>,
    pub(super) floors: usize,
    pub(super) truth_floors: usize,
    pub(super) stairs: usize,
    pub(super) truth_stairs: usize,
    pub(super) stairs_matched: usize,
    pub(super) room_details: Vec<RoomDetail>,
    /// How the truth's open-plan spaces were read: `None` without any, else `Some(true)` when as
    /// one room each (the reading with the higher mean IoU).
    pub(super) open_plan_joined: Option<bool>,
}

/// A graph stair matches a truth stair between the same storeys when its foot and its head each lie
/// within this of the truth's landings, horizontally, metres (a landing is about 1 m across; the
/// cameras' path marks where they stood on it).
pub const STAIR_MATCH_M: f64 = 1.0;

/// Graph stairs matched one to one to truth stairs ([`STAIR_MATCH_M`]), nearest first.
fn match_stairs(graph: &SceneGraph, truth: &SceneTruth) -> usize {
    let g_from_w = graph.config().world_up.gravity_from_world();
    let flat = |p: [f64; 3]| {
        let g = g_from_w * zing3d_geometry::nalgebra::Vector3::from(p);
        [g.x, g.y]
    };
    let mut pairs: Vec<(f64, usize, usize)> = Vec::new();
    for (i, s) in graph.stairs().iter().enumerate() {
        for (j, t) in truth.stairs.iter().enumerate() {
            if (s.lower, s.upper) != (t.lower_floor, t.upper_floor) {
                continue;
            }
            let d = |a: [f64; 2], b: [f64; 2]| (a[0] - b[0]).hypot(a[1] - b[1]);
            let (foot, head) = (
                d(flat(s.bottom_in_world.coords.into()), flat(t.bottom)),
                d(flat(s.top_in_world.coords.into()), flat(t.top)),
            );
            if foot <= STAIR_MATCH_M && head <= STAIR_MATCH_M {
                pairs.push((foot.max(head), i, j));
            }
        }
    }
    pairs.sort_by(|a, b| a.0.total_cmp(&b.0));
    let (mut used_g, mut used_t) = (Vec::new(), Vec::new());
    for (_, i, j) in pairs {
        if !used_g.contains(&i) && !used_t.contains(&j) {
            used_g.push(i);
            used_t.push(j);
        }
    }
    used_g.len()
}

/// Rooms, doorways and storeys of the graph against the truth. `node_details` are the node matching's
/// (its primary matches place objects in rooms).
///
/// An open-plan space of the truth (rooms joined by an open opening) may be mapped as one room or
/// as its rooms: both readings are scored and the one with the higher mean IoU over its units is
/// reported ([`RoomScores::open_plan_joined`]). Read as one, the space is one truth room (the union
/// of its outlines, typed right when the graph's type is any of its rooms'), and its openings are no
/// doorways to find.
pub(super) fn score_rooms(
    graph: &SceneGraph,
    truth: &SceneTruth,
    node_details: &[NodeDetail],
    cfg: &TruthEvalConfig,
) -> RoomScores {
    let apart = score_reading(graph, truth, node_details, cfg, &truth_units(truth, false), false);
    if !truth.doorways.iter().any(|d| d.open) {
        return apart;
    }
    let joined = score_reading(graph, truth, node_details, cfg, &truth_units(truth, true), true);
    let mean_iou = |s: &RoomScores| {
        s.room_details.iter().map(|d| d.iou).sum::<f64>() / s.room_details.len().max(1) as f64
    };
    let mut best = if mean_iou(&joined) > mean_iou(&apart) { joined } else { apart };
    best.open_plan_joined = Some(best.room_details.iter().any(|d| !d.joined.is_empty()));
    best
}

/// [`score_rooms`] for one reading of the truth: `units` of its rooms (indices), and whether open
/// openings are left out of the doorways (`joined`).
fn score_reading(
    graph: &SceneGraph,
    truth: &SceneTruth,
    node_details: &[NodeDetail],
    cfg: &TruthEvalConfig,
    units: &[Vec<usize>],
    joined: bool,
) -> RoomScores {
    let g_from_w = truth.up().gravity_from_world();

    // Footprints, and the optimal one-to-one matching on polygon IoU (pairs of IoU 0 are no match).
    let graph_rooms: Vec<(RoomId, &RoomNode, Placed)> =
        graph.rooms().filter_map(|(id, r)| graph_place(r, &g_from_w).map(|p| (id, r, p))).collect();
    let truth_rooms: Vec<Option<Placed>> = truth.rooms.iter().map(|r| truth_place(r, &g_from_w)).collect();
    let ious: Vec<Vec<f64>> = units
        .iter()
        .map(|u| {
            let placed: Option<Vec<&Placed>> = u.iter().map(|&i| truth_rooms[i].as_ref()).collect();
            graph_rooms
                .iter()
                .map(|(_, _, g)| placed.as_ref().map_or(0.0, |p| room_iou(p, g, cfg.storey_gap_m)))
                .collect()
        })
        .collect();
    let cost: Vec<Vec<f64>> = ious.iter().map(|row| row.iter().map(|iou| 1.0 - iou).collect()).collect();
    let assigned = min_cost_assignment(&cost);
    let room_details: Vec<RoomDetail> = units
        .iter()
        .zip(&assigned)
        .enumerate()
        .map(|(ui, (u, j))| {
            let t = &truth.rooms[u[0]];
            let matched = j.filter(|&j| ious[ui][j] > 0.0).map(|j| (&graph_rooms[j], ious[ui][j]));
            RoomDetail {
                truth: t.id,
                truth_room_type: t.room_type.clone(),
                room: matched.map(|((id, _, _), _)| *id),
                room_type: matched.map(|((_, r, _), _)| r.room_type.clone()),
                iou: matched.map_or(0.0, |(_, iou)| iou),
                from_region: matched.map(|((_, r, _), _)| r.region.is_some()),
                type_correct: matched.map(|((_, r, _), _)| {
                    u.iter().any(|&i| {
                        normalize_room_type(&r.room_type) == normalize_room_type(&truth.rooms[i].room_type)
                    })
                }),
                joined: u[1..].iter().map(|&i| truth.rooms[i].id).collect(),
            }
        })
        .collect();
    // Every truth room of a unit is in the unit's graph room.
    let room_of_truth: BTreeMap<u32, RoomId> = room_details
        .iter()
        .filter_map(|d| d.room.map(|r| (d, r)))
        .flat_map(|(d, r)| std::iter::once(d.truth).chain(d.joined.iter().copied()).map(move |t| (t, r)))
        .collect();
    let rooms_matched = room_details.iter().filter(|d| d.room.is_some()).count();
    let matching_defined = !graph_rooms.is_empty() && !truth.rooms.is_empty();
    let room_iou_median = if matching_defined {
        super::median(&room_details.iter().map(|d| d.iou).collect::<Vec<_>>())
    } else {
        None
    };
    let types_correct = room_details.iter().filter(|d| d.type_correct == Some(true)).count();

    // Objects: a primary match is in the right room when its graph room is the one matched to its
    // truth object's room.
    let placed: Vec<bool> = node_details
        .iter()
        .filter(|d| d.primary)
        .filter_map(|d| {
            let truth_room = truth.object(d.truth?)?.room;
            let node_room = graph.object(d.node).and_then(|o| o.room());
            Some(node_room.is_some() && node_room == room_of_truth.get(&truth_room).copied())
        })
        .collect();
    let object_in_room_accuracy = if matching_defined {
        super::ratio(placed.iter().filter(|ok| **ok).count(), placed.len())
    } else {
        None
    };

    // Doorways: positions across up within `doorway_max_m`, one-to-one.
    let across = |p: &Point3<f64>| {
        let q = g_from_w * p;
        [q.x, q.y]
    };
    let graph_doors: Vec<((RoomId, RoomId), [f64; 2])> =
        graph.doorways().map(|(rooms, d)| (rooms, across(&d.position_in_world))).collect();
    let doorways: Vec<&crate::truth::TruthDoorway> =
        truth.doorways.iter().filter(|d| !(joined && d.open)).collect();
    let truth_doors: Vec<[f64; 2]> = doorways.iter().map(|d| across(&d.position_point())).collect();
    let doorway_pairs = match_points_within(
        &graph_doors.iter().map(|(_, p)| *p).collect::<Vec<_>>(),
        &truth_doors,
        cfg.doorway_max_m,
    );
    // A matched doorway joins the right rooms when its two graph rooms are those matched to the truth
    // doorway's two rooms.
    let rooms_right = doorway_pairs
        .iter()
        .filter(|&&(gi, ti)| {
            let (a, b) = graph_doors[gi].0;
            let [ta, tb] = doorways[ti].rooms;
            match (room_of_truth.get(&ta), room_of_truth.get(&tb)) {
                (Some(&ra), Some(&rb)) => (ra.min(rb), ra.max(rb)) == (a.min(b), a.max(b)),
                _ => false,
            }
        })
        .count();

    // Storeys: the heights of the graph's region outlines along up, clustered.
    let heights: Vec<f64> = graph
        .rooms()
        .filter_map(|(_, r)| r.region.as_ref())
        .filter(|r| !r.polygon_in_world.is_empty())
        .map(|r| {
            let sum: f64 = r.polygon_in_world.iter().map(|p| (g_from_w * p).z).sum();
            sum / r.polygon_in_world.len() as f64
        })
        .collect();

    RoomScores {
        room_count: graph.num_rooms(),
        truth_room_count: units.len(),
        rooms_matched,
        room_iou_median,
        room_type_precision: super::ratio(types_correct, rooms_matched),
        object_in_room_accuracy,
        doorway_count: graph_doors.len(),
        truth_doorway_count: truth_doors.len(),
        doorways_matched: doorway_pairs.len(),
        doorway_precision: super::ratio(doorway_pairs.len(), graph_doors.len()),
        doorway_recall: super::ratio(doorway_pairs.len(), truth_doors.len()),
        doorway_rooms_correct: super::ratio(rooms_right, doorway_pairs.len()),
        floors: count_storeys(&heights, cfg.storey_gap_m),
        truth_floors: truth.num_floors(),
        stairs: graph.stairs().len(),
        truth_stairs: truth.stairs.len(),
        stairs_matched: match_stairs(graph, truth),
        room_details,
        open_plan_joined: None,
    }
}

#[cfg(test)]
mod tests;
