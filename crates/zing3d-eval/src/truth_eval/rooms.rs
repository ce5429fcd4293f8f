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

/// Polygon IoU of two rooms' footprints; 0 when their floors are more than `storey_gap_m` apart
/// along up (rooms on two storeys do not overlap, whatever their outlines across up).
fn room_iou(a: &Placed, b: &Placed, storey_gap_m: f64) -> f64 {
    if (a.floor_m - b.floor_m).abs() > storey_gap_m {
        return 0.0;
    }
    polygon_iou(&a.footprint, &b.footprint)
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
pub(super) fn polygon_iou(a: &[[f64; 2]], b: &[[f64; 2]]) -> f64 {
    if a.len() < 3 || b.len() < 3 {
        return 0.0;
    }
    let (ya, yb) = (y_range(a), y_range(b));
    let (lo, hi) = (ya.0.min(yb.0), ya.1.max(yb.1));
    if !(hi - lo).is_finite() {
        return 0.0;
    }
    let step = SCANLINE_STEP_M.max((hi - lo) / MAX_SCANLINES);
    let (first, last) = ((lo / step).floor() as i64, (hi / step).ceil() as i64);
    let (mut ra, mut rb) = (Vec::new(), Vec::new());
    let (mut area_a, mut area_b, mut inter) = (0.0, 0.0, 0.0);
    for k in first..last {
        let y = (k as f64 + 0.5) * step;
        row_intervals(a, y, &mut ra);
        row_intervals(b, y, &mut rb);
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
    /// Whether the two room types agree after `normalize_room_type` (matched rooms only).
    pub type_correct: Option<bool>,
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
pub(super) fn score_rooms(
    graph: &SceneGraph,
    truth: &SceneTruth,
    node_details: &[NodeDetail],
    cfg: &TruthEvalConfig,
) -> RoomScores {
    let g_from_w = truth.up().gravity_from_world();

    // Footprints, and the optimal one-to-one matching on polygon IoU (pairs of IoU 0 are no match).
    let graph_rooms: Vec<(RoomId, &RoomNode, Placed)> =
        graph.rooms().filter_map(|(id, r)| graph_place(r, &g_from_w).map(|p| (id, r, p))).collect();
    let truth_rooms: Vec<Option<Placed>> = truth.rooms.iter().map(|r| truth_place(r, &g_from_w)).collect();
    let ious: Vec<Vec<f64>> = truth_rooms
        .iter()
        .map(|t| {
            graph_rooms
                .iter()
                .map(|(_, _, g)| t.as_ref().map_or(0.0, |t| room_iou(t, g, cfg.storey_gap_m)))
                .collect()
        })
        .collect();
    let cost: Vec<Vec<f64>> = ious.iter().map(|row| row.iter().map(|iou| 1.0 - iou).collect()).collect();
    let assigned = min_cost_assignment(&cost);
    let room_details: Vec<RoomDetail> = truth
        .rooms
        .iter()
        .zip(&assigned)
        .enumerate()
        .map(|(ti, (t, j))| {
            let matched = j.filter(|&j| ious[ti][j] > 0.0).map(|j| (&graph_rooms[j], ious[ti][j]));
            RoomDetail {
                truth: t.id,
                truth_room_type: t.room_type.clone(),
                room: matched.map(|((id, _, _), _)| *id),
                room_type: matched.map(|((_, r, _), _)| r.room_type.clone()),
                iou: matched.map_or(0.0, |(_, iou)| iou),
                from_region: matched.map(|((_, r, _), _)| r.region.is_some()),
                type_correct: matched.map(|((_, r, _), _)| {
                    normalize_room_type(&r.room_type) == normalize_room_type(&t.room_type)
                }),
            }
        })
        .collect();
    let room_of_truth: BTreeMap<u32, RoomId> =
        room_details.iter().filter_map(|d| d.room.map(|r| (d.truth, r))).collect();
    let rooms_matched = room_of_truth.len();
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
    let truth_doors: Vec<[f64; 2]> = truth.doorways.iter().map(|d| across(&d.position_point())).collect();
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
            let [ta, tb] = truth.doorways[ti].rooms;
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
        truth_room_count: truth.rooms.len(),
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
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::fixtures::{box_cloud, empty_graph, eval, kitchen, node_from};
    use crate::truth::TruthDoorway;
    use zing3d_graph::{Doorway, RoomRegion};

    fn rect(x0: f64, y0: f64, x1: f64, y1: f64) -> Footprint {
        vec![[x0, y0], [x1, y0], [x1, y1], [x0, y1]]
    }

    /// An L: the square [0, 2] x [0, 2] without its top-right quarter (area 3), counter-clockwise.
    fn l_shape() -> Footprint {
        vec![[0.0, 0.0], [2.0, 0.0], [2.0, 1.0], [1.0, 1.0], [1.0, 2.0], [0.0, 2.0]]
    }

    #[test]
    fn polygon_iou_identical_disjoint_half_and_l_shape() {
        let a = rect(0.0, 0.0, 2.0, 2.0);
        assert_eq!(polygon_iou(&a, &a), 1.0);
        assert_eq!(polygon_iou(&a, &rect(3.0, 0.0, 5.0, 2.0)), 0.0);
        // Touching along an edge: no area in common.
        assert_eq!(polygon_iou(&a, &rect(2.0, 0.0, 4.0, 2.0)), 0.0);
        // Half of each overlaps: 2 / 6.
        assert!((polygon_iou(&a, &rect(1.0, 0.0, 3.0, 2.0)) - 1.0 / 3.0).abs() < 1e-9);
        // The L inside its bounding square: 3 / 4, either way round and either orientation.
        let l = l_shape();
        assert!((polygon_iou(&l, &a) - 0.75).abs() < 1e-9);
        assert!((polygon_iou(&a, &l) - 0.75).abs() < 1e-9);
        let clockwise: Footprint = l.iter().rev().copied().collect();
        assert!((polygon_iou(&clockwise, &a) - 0.75).abs() < 1e-9);
        // The L against the missing quarter: disjoint; against the bottom half: 2 / 3.
        assert_eq!(polygon_iou(&l, &rect(1.0, 1.0, 2.0, 2.0)), 0.0);
        assert!((polygon_iou(&l, &rect(0.0, 0.0, 2.0, 1.0)) - 2.0 / 3.0).abs() < 1e-9);
        // Off the scanline grid and slanted: a triangle of area 0.5 in the unit square.
        let tri = vec![[0.0, 0.0], [1.0, 0.0], [0.0, 1.0]];
        assert!((polygon_iou(&tri, &rect(0.0, 0.0, 1.0, 1.0)) - 0.5).abs() < 1e-3);
        assert_eq!(polygon_iou(&a, &[[0.0, 0.0], [1.0, 1.0]]), 0.0, "no area");
    }

    #[test]
    fn hungarian_finds_the_optimum_greedy_misses() {
        // Greedy takes (0, 0) at 1 and is left with (1, 1) at 10; the optimum is 2 + 2.
        let cost = vec![vec![1.0, 2.0], vec![2.0, 10.0]];
        assert_eq!(min_cost_assignment(&cost), vec![Some(1), Some(0)]);
        // More rows than columns: the cheapest row per column, the rest left out.
        let tall = vec![vec![5.0], vec![1.0], vec![3.0]];
        assert_eq!(min_cost_assignment(&tall), vec![None, Some(0), None]);
        // More columns than rows.
        let wide = vec![vec![4.0, 1.0, 3.0], vec![2.0, 0.0, 5.0]];
        assert_eq!(min_cost_assignment(&wide), vec![Some(1), Some(0)]);
        // A 4 x 4 with a known optimum of 13 (rows to columns 1, 0, 2, 3 cost 2 + 6 + 1 + 4).
        let c = vec![
            vec![9.0, 2.0, 7.0, 8.0],
            vec![6.0, 4.0, 3.0, 7.0],
            vec![5.0, 8.0, 1.0, 8.0],
            vec![7.0, 6.0, 9.0, 4.0],
        ];
        let a = min_cost_assignment(&c);
        let total: f64 = a.iter().enumerate().map(|(i, j)| c[i][j.expect("square")]).sum();
        assert_eq!(total, 13.0, "{a:?}");
        assert!(min_cost_assignment(&[]).is_empty());
        assert_eq!(min_cost_assignment(&[vec![f64::NAN, 1.0]]), vec![Some(1)]);
    }

    #[test]
    fn doorways_match_one_to_one_within_reach() {
        let graph = [[0.0, 0.0], [0.3, 0.0], [5.0, 5.0]];
        let truth = [[0.1, 0.0], [0.45, 0.0], [9.0, 9.0]];
        // Nearest-first would give graph 0 the truth at 0.1 and leave graph 1 with 0.15: both match
        // either way, graph 2 and truth 2 are out of reach.
        let pairs = match_points_within(&graph, &truth, 0.5);
        assert_eq!(pairs, vec![(0, 0), (1, 1)]);
        // Two graph doorways near one truth doorway: one matches.
        assert_eq!(match_points_within(&[[0.0, 0.0], [0.2, 0.0]], &[[0.1, 0.0]], 0.5).len(), 1);
        // The most pairs win over the least distance: nearest first would pair graph 0 with truth 0
        // (0.1 m) and leave graph 1 with nothing in reach; graph 0 takes truth 1 (0.3 m) instead.
        let pairs = match_points_within(&[[0.0, 0.0], [0.0, 0.55]], &[[0.0, 0.1], [0.0, -0.3]], 0.5);
        assert_eq!(pairs, vec![(0, 1), (1, 0)]);
        assert!(match_points_within(&[[0.0, 0.0]], &[[0.6, 0.0]], 0.5).is_empty());
    }

    #[test]
    fn storeys_cluster_within_the_gap() {
        assert_eq!(count_storeys(&[], 1.5), 0);
        assert_eq!(count_storeys(&[0.0, 0.2, -0.1], 1.5), 1);
        assert_eq!(count_storeys(&[0.0, 3.0, 0.1, 3.2, 6.1], 1.5), 3);
    }

    /// Truth rooms 1 (kitchen, [0, 4] x [0, 4]) and 2 (bedroom, [4, 8] x [0, 4]) with outlines, a
    /// doorway between them at (4, 2), one storey; the kitchen fixture's objects moved 1 m along x and
    /// y into the kitchen, the lamp kept at (3, 3).
    fn two_rooms() -> SceneTruth {
        let mut t = kitchen();
        for (r, x0) in t.rooms.iter_mut().zip([0.0, 4.0]) {
            r.polygon = vec![[x0, 0.0, 0.0], [x0 + 4.0, 0.0, 0.0], [x0 + 4.0, 4.0, 0.0], [x0, 4.0, 0.0]];
            r.extent_min = [x0, 0.0, 0.0];
            r.extent_max = [x0 + 4.0, 4.0, 2.5];
        }
        t.doorways = vec![TruthDoorway { position: [4.0, 2.0, 0.0], width_m: 0.9, rooms: [1, 2] }];
        t.floors = vec![crate::truth::TruthFloor { index: 0, floor_height_m: 0.0 }];
        for o in t.objects.iter_mut().filter(|o| o.label != "floor lamp") {
            for a in 0..2 {
                o.obb.centre[a] += 1.0;
                o.centroid[a] += 1.0;
                o.aabb_min[a] += 1.0;
                o.aabb_max[a] += 1.0;
            }
        }
        t.validate().expect("valid");
        t
    }

    fn region(points: &[[f64; 2]]) -> RoomRegion {
        RoomRegion {
            polygon_in_world: points.iter().map(|p| Point3::new(p[0], p[1], 0.0)).collect(),
            area_m2: 0.0,
        }
    }

    #[test]
    fn stairs_match_when_both_ends_lie_near_the_truth_landings_between_the_same_storeys() {
        use zing3d_graph::{FloorNode, Stair};
        let mut truth = two_rooms();
        truth.floors.push(crate::truth::TruthFloor { index: 1, floor_height_m: 2.8 });
        truth.stairs = vec![crate::truth::TruthStair {
            lower_floor: 0,
            upper_floor: 1,
            bottom: [1.0, -0.5, 0.0],
            top: [5.0, -0.5, 2.8],
            width_m: 1.0,
        }];
        let mut g = empty_graph();
        let floor = |index: u32, height_m: f64| FloorNode { index, height_m, ceiling_m: None, map: None };
        let stair = |bottom: [f64; 3], top: [f64; 3]| Stair {
            lower: 0,
            upper: 1,
            bottom_in_world: Point3::from(bottom),
            top_in_world: Point3::from(top),
            traversals: 1,
        };
        // One stair 0.6 m and 0.4 m off the landings, one whose head is 1.5 m off.
        let near = stair([1.6, -0.5, 0.0], [4.6, -0.4, 2.8]);
        let far = stair([1.0, -0.5, 0.0], [6.5, -0.5, 2.8]);
        g.set_floor_layer(vec![floor(0, 0.0), floor(1, 2.8)], vec![near, far]).expect("valid");
        let r = eval(&g, &truth);
        assert_eq!((r.stairs, r.truth_stairs, r.stairs_matched), (2, 1, 1), "{r}");
        assert!(r.to_string().contains("stairs: 2 in the graph for 1 true, 1 matched"), "{r}");
        g.set_floor_layer(vec![floor(0, 0.0), floor(1, 2.8)], vec![far]).expect("valid");
        assert_eq!(eval(&g, &truth).stairs_matched, 0);
    }

    fn room_with(room_type: &str, points: &[[f64; 2]]) -> RoomNode {
        let mut r = RoomNode::new(room_type);
        r.region = Some(region(points));
        r
    }

    #[test]
    fn rooms_doorways_objects_and_floors_of_a_segmented_graph() {
        let truth = two_rooms();
        let mut g = empty_graph();
        let ids: Vec<_> = truth
            .objects
            .iter()
            .map(|t| g.insert_object(node_from(&t.label, box_cloud(t.obb.centre, t.obb.half_extents))))
            .collect();
        // The kitchen found as an L (3/4 of it), typed right; the bedroom found whole, typed "office".
        let kitchen_room = g.insert_room(room_with(
            "Kitchen",
            &[[0.0, 0.0], [4.0, 0.0], [4.0, 2.0], [2.0, 2.0], [2.0, 4.0], [0.0, 4.0]],
        ));
        let bedroom = g.insert_room(room_with("office", &rect(4.0, 0.0, 8.0, 4.0)));
        // A third, VLM-only room without region or extent: counted, never matched.
        g.insert_room(RoomNode::new("hallway"));
        for &id in &ids[..3] {
            g.set_object_room(id, Some(kitchen_room)).expect("exists");
        }
        g.set_object_room(ids[3], Some(bedroom)).expect("exists");
        let door = Doorway { position_in_world: Point3::new(4.1, 2.3, 0.0), width_m: 0.8 };
        g.set_room_edge(kitchen_room, bedroom, 0, Some(door)).expect("rooms exist");
        let r = eval(&g, &truth);
        assert_eq!((r.room_count, r.truth_room_count, r.rooms_matched), (3, 2, 2), "{r}");
        // IoUs 0.75 and 1: median 0.875.
        assert!((r.room_iou_median.expect("defined") - 0.875).abs() < 1e-9, "{r:?}");
        assert_eq!(r.room_type_precision, Some(0.5));
        // Three objects in the kitchen, the lamp placed in the bedroom: 3 / 4.
        assert_eq!(r.matched, 4);
        assert_eq!(r.object_in_room_accuracy, Some(0.75));
        assert_eq!((r.doorway_count, r.truth_doorway_count, r.doorways_matched), (1, 1, 1));
        assert_eq!(
            (r.doorway_precision, r.doorway_recall, r.doorway_rooms_correct),
            (Some(1.0), Some(1.0), Some(1.0))
        );
        assert_eq!((r.floors, r.truth_floors), (1, 1));
        assert_eq!(r.room_details[1].room, Some(bedroom));
        assert_eq!(r.room_details[1].type_correct, Some(false));
        let text = r.to_string();
        assert!(text.contains("rooms: 3 in the graph for 2 true, 2 matched: IoU median 0.875"), "{text}");
        assert!(text.contains("doorways: 1 in the graph for 1 true, 1 matched within 0.50 m"), "{text}");
        assert!(text.contains("floors: 1 in the graph for 1 true"), "{text}");

        // The doorway 0.6 m from the truth's: no match.
        let far = Doorway { position_in_world: Point3::new(4.1, 2.6, 0.0), width_m: 0.8 };
        g.set_room_edge(kitchen_room, bedroom, 0, Some(far)).expect("rooms exist");
        let r = eval(&g, &truth);
        assert_eq!(
            (r.doorway_precision, r.doorway_recall, r.doorway_rooms_correct),
            (Some(0.0), Some(0.0), None)
        );
    }

    #[test]
    fn doorway_joining_other_rooms_and_a_second_storey() {
        let truth = two_rooms();
        let mut g = empty_graph();
        // The kitchen found short of its north wall: IoU 0.875.
        let a = g.insert_room(room_with("kitchen", &rect(0.0, 0.0, 4.0, 3.5)));
        let b = g.insert_room(room_with("bedroom", &rect(4.0, 0.0, 8.0, 4.0)));
        // A room upstairs, 3 m up, over the kitchen: the kitchen's very outline across up (IoU 1
        // there), but another storey, so no overlap and no match.
        let mut up = room_with("bedroom", &rect(0.0, 0.0, 4.0, 4.0));
        for p in &mut up.region.as_mut().expect("region").polygon_in_world {
            p.z = 3.0;
        }
        let c = g.insert_room(up);
        g.set_room_edge(
            a,
            c,
            0,
            Some(Doorway { position_in_world: Point3::new(4.0, 2.0, 0.0), width_m: 0.9 }),
        )
        .expect("rooms exist");
        let r = eval(&g, &truth);
        assert_eq!(r.room_details.iter().map(|d| d.room).collect::<Vec<_>>(), vec![Some(a), Some(b)]);
        assert_eq!(
            (r.doorways_matched, r.doorway_rooms_correct),
            (1, Some(0.0)),
            "joins a and c, not a and b"
        );
        assert_eq!((r.floors, r.truth_floors), (2, 1));
        assert_eq!((r.room_details[0].iou, r.room_iou_median), (0.875, Some(0.9375)));
        assert_eq!(r.room_type_precision, Some(1.0));
        assert_eq!(r.object_in_room_accuracy, None, "the graph has no objects: no primary matches");
    }

    #[test]
    fn vlm_rooms_score_by_their_extent_and_no_rooms_is_null() {
        let truth = two_rooms();
        let r = eval(&empty_graph(), &truth);
        assert_eq!((r.room_count, r.truth_room_count, r.floors, r.truth_floors), (0, 2, 0, 1));
        assert_eq!((r.room_iou_median, r.room_type_precision, r.object_in_room_accuracy), (None, None, None));
        assert_eq!((r.doorway_precision, r.doorway_recall), (None, Some(0.0)));
        // An old graph: one room with an extent only, half of the kitchen.
        let mut g = empty_graph();
        g.insert_room(
            RoomNode::new("kitchen")
                .with_extent(Aabb::new(Point3::new(0.0, 0.0, 0.0), Point3::new(2.0, 4.0, 2.5))),
        );
        let r = eval(&g, &truth);
        // IoUs 0.5 (kitchen) and 0 (bedroom, unmatched): median 0.25.
        assert!((r.room_iou_median.expect("defined") - 0.25).abs() < 1e-9, "{r:?}");
        assert_eq!(r.room_details[0].from_region, Some(false));
        assert_eq!(r.room_details[1].room, None);
        assert_eq!(r.floors, 0, "no regions: no storeys known");
        // Old truth without outlines: the extents stand for them, the same scores.
        let mut old = two_rooms();
        for room in &mut old.rooms {
            room.polygon.clear();
        }
        old.floors.clear();
        let r_old = eval(&g, &old);
        assert_eq!((r_old.room_iou_median, r_old.truth_floors), (r.room_iou_median, 1));
    }
}
