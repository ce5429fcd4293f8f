//! Rooms from the map: the regions of the room segmentation ([`super::regions`]) made the graph's
//! room layer (docs/mapping.md, "Rooms from the map").
//!
//! - **A room per region.** Each region of the floor plan is a room with its outline, area and
//!   extent (the outline from the floor up to the ceiling, or 2.5 m).
//! - **Ids survive growth.** A region keeps the id of the room that held most of its cells before
//!   (its old outline, or for a room known only from the VLM, its extent), when that is at least
//!   [`KEEP_ID_SHARE`] of the region; each old room goes to one region at most. Old rooms no region
//!   kept are removed.
//! - **Objects** hang under the region that holds most of their footprint's floor cells, or, over no
//!   floor cell (a picture on a wall), the region nearest their centroid.
//! - **Room types** are the votes of the objects in a region (each object's room types from the VLM,
//!   one vote in all per object) and of the cameras that stood in it ([`RoomConfig::camera_vote`]
//!   per frame); a region without votes is `unknown`.
//! - **Adjacency** is the doorways: two rooms are adjacent where the segmentation found a doorway
//!   between them, with the traversals the cameras made from one to the other.

use std::collections::{BTreeMap, BTreeSet};

use serde::{Deserialize, Serialize};
use zing3d_geometry::nalgebra::{Point3, Rotation3, Vector3};
use zing3d_geometry::{Aabb, Traversability, point_in_polygon, storey_of_height};
use zing3d_graph::{Doorway, ObjectId, RoomId, RoomNode, RoomRegion, SceneGraph};
use zing3d_scene2d::normalize_room_type;

use super::regions::{FloorPlan, Segmentation, nearest_labels, outline, segment};
use crate::config::RoomConfig;
use crate::error::Result;

/// A region keeps an old room's id when at least this share of its cells lay in that room.
pub const KEEP_ID_SHARE: f64 = 0.25;
/// The largest floor plan segmented, cells (a 300 m x 300 m floor at 0.1 m).
const MAX_PLAN_CELLS: usize = 9_000_000;
/// Height of a room's extent when no ceiling was seen, metres.
const DEFAULT_ROOM_HEIGHT_M: f64 = 2.5;
/// An object's footprint is read on at most this many cells per side (a coarser step beyond).
const MAX_FOOTPRINT_SIDE_CELLS: i64 = 64;
/// Outlines are simplified to within this many cells.
const OUTLINE_TOLERANCE_CELLS: f64 = 1.0;
/// The room type of a region nobody voted on.
pub const UNKNOWN_ROOM_TYPE: &str = "unknown";

/// The evidence the room types are voted from, kept across chunks (in the engine's checkpoint).
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct RoomVotes {
    /// Per object, the room types the VLM gave it (the chunk's, or its own), with their counts.
    pub objects: BTreeMap<ObjectId, BTreeMap<String, f64>>,
    /// Per frame, in order: where the camera stood (world frame) and the chunk's room type.
    pub cameras: Vec<CameraVote>,
}

/// A frame's camera position and its chunk's room type.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CameraVote {
    /// Camera centre, world frame, metres.
    pub position: [f64; 3],
    /// The chunk's room type, normalised.
    pub room_type: String,
}

impl RoomVotes {
    /// One vote of `room_type` for an object (an empty type is no vote).
    pub(crate) fn vote_object(&mut self, id: ObjectId, room_type: &str) {
        let t = normalize_room_type(room_type);
        if !t.is_empty() {
            *self.objects.entry(id).or_default().entry(t).or_default() += 1.0;
        }
    }

    /// Moves the votes of `gone` to `keep` (merged objects).
    pub(crate) fn merge_objects(&mut self, keep: ObjectId, gone: ObjectId) {
        if let Some(v) = self.objects.remove(&gone) {
            let k = self.objects.entry(keep).or_default();
            for (t, c) in v {
                *k.entry(t).or_default() += c;
            }
        }
    }
}

/// What laying out the rooms did.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub(crate) struct Laid {
    /// Rooms after.
    pub rooms: usize,
    /// Doorways after.
    pub doorways: usize,
    /// Rooms new this time.
    pub added: usize,
    /// Rooms removed (no region kept them).
    pub removed: usize,
}

/// The floor plan's frame: cells to world points.
struct PlanFrame {
    world_from_gravity: Rotation3<f64>,
    gravity_from_world: Rotation3<f64>,
    floor_m: f64,
    cell_m: f64,
}

impl PlanFrame {
    /// A gravity-frame horizontal point at floor height, in the world.
    fn world(&self, x: f64, y: f64) -> Point3<f64> {
        Point3::from(self.world_from_gravity * Vector3::new(x, y, self.floor_m))
    }

    /// The gravity-frame horizontal coordinates of a world point.
    fn horizontal(&self, p: &Point3<f64>) -> [f64; 2] {
        let g = self.gravity_from_world * p.coords;
        [g.x, g.y]
    }

    /// The horizontal bounding rectangle of a box's footprint.
    fn footprint(&self, b: &Aabb) -> ([f64; 2], [f64; 2]) {
        b.corners()
            .iter()
            .map(|c| self.horizontal(c))
            .fold(([f64::INFINITY; 2], [f64::NEG_INFINITY; 2]), |(lo, hi), h| {
                ([lo[0].min(h[0]), lo[1].min(h[1])], [hi[0].max(h[0]), hi[1].max(h[1])])
            })
    }

    /// The grid cell under a horizontal point.
    fn cell(&self, [x, y]: [f64; 2]) -> (i32, i32) {
        ((x / self.cell_m).floor() as i32, (y / self.cell_m).floor() as i32)
    }

    /// The centre of a grid cell.
    fn centre(&self, (i, j): (i32, i32)) -> [f64; 2] {
        [(f64::from(i) + 0.5) * self.cell_m, (f64::from(j) + 0.5) * self.cell_m]
    }
}

/// One storey's room floor plan ([`crate::structure::Structure::room_floor_on`]) and ceiling.
pub(crate) struct StoreyPlan {
    /// The floor plan, at the storey's floor height.
    pub floor: Traversability,
    /// The storey's ceiling height along up, when seen.
    pub ceiling_m: Option<f64>,
}

/// An object belongs to the highest storey whose floor lies at most this far above the bottom of
/// its box, metres (a box's bottom dips under its floor by depth noise; a ceiling lamp hangs far
/// above the floor below the next storey).
const OBJECT_UNDER_FLOOR_M: f64 = 0.3;
/// A camera stands on the highest storey whose floor lies at least this far below it, metres.
const CAMERA_ABOVE_FLOOR_M: f64 = 0.3;

/// The region of a storey under a world point, if any.
type RegionAt<'a> = Box<dyn Fn(&Point3<f64>) -> Option<usize> + 'a>;

/// A storey's regions and their frame.
struct StoreySeg {
    seg: Segmentation,
    frame: PlanFrame,
    ceiling_m: Option<f64>,
}

/// Makes the regions of every storey's room floor plan (lowest first) the graph's rooms, each room
/// on its storey; rooms at the two ends of a stair (`stairs`: storeys and world points of its foot
/// and head) are adjacent with no doorway. Returns `None` (the graph unchanged) when no plan has a
/// region.
pub(crate) fn lay_out_rooms(
    graph: &mut SceneGraph,
    storeys: &[StoreyPlan],
    stairs: &[super::storeys::StairEnds],
    votes: &RoomVotes,
    config: &RoomConfig,
) -> Result<Option<Laid>> {
    let mut segs: Vec<Option<StoreySeg>> = Vec::with_capacity(storeys.len());
    for s in storeys {
        let floor = &s.floor;
        let seg =
            FloorPlan::from_cells(&floor.cells, floor.cell_m, MAX_PLAN_CELLS).map(|p| segment(p, config));
        segs.push(seg.filter(|seg| !seg.regions.is_empty()).map(|seg| StoreySeg {
            seg,
            frame: PlanFrame {
                world_from_gravity: floor.gravity_from_world.inverse(),
                gravity_from_world: floor.gravity_from_world,
                floor_m: floor.floor_m,
                cell_m: floor.cell_m,
            },
            ceiling_m: s.ceiling_m,
        }));
    }
    if segs.iter().all(Option::is_none) {
        return Ok(None);
    }
    let floors: Vec<f64> = storeys.iter().map(|s| s.floor.floor_m).collect();
    let g_from_w = graph.config().world_up.gravity_from_world();
    let height = |p: &Point3<f64>| (g_from_w * p.coords).z;
    let object_storey: BTreeMap<ObjectId, usize> = graph
        .objects()
        .map(|(id, o)| {
            let bottom = o.bbox().corners().iter().map(&height).fold(f64::INFINITY, f64::min);
            (id, storey_of_height(&floors, bottom, -OBJECT_UNDER_FLOOR_M))
        })
        .collect();
    let camera_storey: Vec<usize> = votes
        .cameras
        .iter()
        .map(|c| storey_of_height(&floors, height(&Point3::from(c.position)), CAMERA_ABOVE_FLOOR_M))
        .collect();
    let mut laid = Laid::default();
    let mut ids: Vec<Vec<RoomId>> = vec![Vec::new(); storeys.len()];
    let mut object_room: BTreeMap<ObjectId, RoomId> = BTreeMap::new();
    let mut edges: BTreeMap<(RoomId, RoomId), (u32, Option<Doorway>)> = BTreeMap::new();
    let mut region_at: Vec<RegionAt<'_>> = Vec::new();
    for (k, s) in segs.iter().enumerate() {
        let Some(s) = s else {
            region_at.push(Box::new(|_| None));
            continue;
        };
        let on_storey = |room: &RoomNode| room.floor.map_or(k == 0, |f| f as usize == k);
        let kept = keep_ids(graph, &s.seg, &s.frame, on_storey);
        let near = nearest_labels(&s.seg.plan, &s.seg.labels);
        let label_at = move |p: &Point3<f64>| -> Option<usize> {
            let (i, j) = clamp_into(&s.seg.plan, s.frame.cell(s.frame.horizontal(p)));
            s.seg.plan.index_of((i, j)).and_then(|c| near[c])
        };
        let object_region: BTreeMap<ObjectId, usize> = graph
            .objects()
            .filter(|(id, _)| object_storey.get(id) == Some(&k))
            .filter_map(|(id, o)| {
                footprint_region(&s.seg, &s.frame, o.bbox())
                    .or_else(|| label_at(&o.centroid()))
                    .map(|r| (id, r))
            })
            .collect();
        let camera_regions: Vec<Option<usize>> = votes
            .cameras
            .iter()
            .zip(&camera_storey)
            .map(|(c, &ck)| if ck == k { label_at(&Point3::from(c.position)) } else { None })
            .collect();
        let types = room_types(graph, &s.seg, &kept, &object_region, votes, &camera_regions, config);
        let storey_ids = upsert_rooms(graph, s, k, &kept, &types, &mut laid)?;
        for (&o, &r) in &object_region {
            object_room.insert(o, storey_ids[r]);
        }
        // Adjacency on the storey: the doorways, with the cameras' traversals.
        let mut traversals: BTreeMap<(usize, usize), u32> = BTreeMap::new();
        for w in camera_regions.windows(2) {
            if let [Some(a), Some(b)] = w
                && a != b
            {
                *traversals.entry(((*a).min(*b), (*a).max(*b))).or_default() += 1;
            }
        }
        for d in &s.seg.doors {
            let [x, y] = s.frame.centre(s.seg.plan.coords_of(d.cell));
            let doorway = Doorway { position_in_world: s.frame.world(x, y), width_m: d.width_m };
            let (a, b) = (storey_ids[d.regions.0], storey_ids[d.regions.1]);
            let count = traversals.get(&d.regions).copied().unwrap_or(0);
            edges.insert((a.min(b), a.max(b)), (count, Some(doorway)));
        }
        ids[k] = storey_ids;
        region_at.push(Box::new(label_at));
    }
    // Stairs join the rooms at their ends.
    for &(lower, upper, bottom, top, traversals) in stairs {
        let room = |k: usize, p: &Point3<f64>| region_at.get(k).and_then(|f| f(p)).map(|r| ids[k][r]);
        if let (Some(a), Some(b)) = (room(lower, &bottom), room(upper, &top))
            && a != b
        {
            edges.entry((a.min(b), a.max(b))).or_insert((traversals, None));
        }
    }
    drop(region_at);
    for (&o, &r) in &object_room {
        if graph.object(o).and_then(|n| n.room()) != Some(r) {
            graph.set_object_room(o, Some(r))?;
        }
    }
    let keep: BTreeSet<RoomId> = ids.iter().flatten().copied().collect();
    let gone: Vec<RoomId> = graph.rooms().map(|(id, _)| id).filter(|id| !keep.contains(id)).collect();
    for id in gone {
        graph.remove_room(id);
        laid.removed += 1;
    }
    number_instances(graph);
    let stale: Vec<(RoomId, RoomId)> =
        graph.room_adjacencies().map(|(k, _)| k).filter(|k| !edges.contains_key(k)).collect();
    for (a, b) in stale {
        graph.remove_room_adjacency(a, b);
    }
    for (&(a, b), &(count, doorway)) in &edges {
        graph.set_room_edge(a, b, count, doorway)?;
    }
    laid.rooms = graph.num_rooms();
    laid.doorways = edges.values().filter(|(_, d)| d.is_some()).count();
    Ok(Some(laid))
}

/// Each region's room type: the votes of its objects and cameras; no vote, the type the kept room
/// had (a state restored from before the votes were kept), else unknown.
fn room_types(
    graph: &SceneGraph,
    seg: &Segmentation,
    kept: &BTreeMap<usize, RoomId>,
    object_region: &BTreeMap<ObjectId, usize>,
    votes: &RoomVotes,
    camera_regions: &[Option<usize>],
    config: &RoomConfig,
) -> Vec<String> {
    let mut tallies: Vec<BTreeMap<String, f64>> = vec![BTreeMap::new(); seg.regions.len()];
    for (id, &r) in object_region {
        if let Some(v) = votes.objects.get(id) {
            let total: f64 = v.values().sum();
            if total > 0.0 {
                for (t, c) in v {
                    *tallies[r].entry(t.clone()).or_default() += c / total;
                }
            }
        }
    }
    for (c, r) in votes.cameras.iter().zip(camera_regions) {
        if let Some(r) = r
            && !c.room_type.is_empty()
        {
            *tallies[*r].entry(c.room_type.clone()).or_default() += config.camera_vote;
        }
    }
    tallies
        .iter()
        .enumerate()
        .map(|(r, t)| {
            t.iter()
                .filter(|(_, v)| **v > 0.0)
                .max_by(|a, b| a.1.total_cmp(b.1).then(b.0.cmp(a.0)))
                .map(|(k, _)| k.clone())
                .or_else(|| kept.get(&r).and_then(|id| graph.room(*id)).map(|room| room.room_type.clone()))
                .unwrap_or_else(|| UNKNOWN_ROOM_TYPE.to_owned())
        })
        .collect()
}

/// The rooms of storey `k`'s regions: kept ids updated, new ones inserted; their ids by region.
fn upsert_rooms(
    graph: &mut SceneGraph,
    s: &StoreySeg,
    k: usize,
    kept: &BTreeMap<usize, RoomId>,
    types: &[String],
    laid: &mut Laid,
) -> Result<Vec<RoomId>> {
    let (seg, frame) = (&s.seg, &s.frame);
    let height = s.ceiling_m.map_or(DEFAULT_ROOM_HEIGHT_M, |c| (c - frame.floor_m).max(0.5));
    let up = graph.config().world_up.up();
    let floor = u32::try_from(k).ok();
    let mut ids: Vec<RoomId> = Vec::with_capacity(seg.regions.len());
    for (r, region) in seg.regions.iter().enumerate() {
        let ring = outline(&seg.plan, &seg.labels, r, &region.cells, OUTLINE_TOLERANCE_CELLS);
        let polygon_in_world: Vec<Point3<f64>> = ring
            .iter()
            .map(|&[x, y]| {
                let (i, j) = (f64::from(seg.plan.origin.0) + x, f64::from(seg.plan.origin.1) + y);
                frame.world(i * frame.cell_m, j * frame.cell_m)
            })
            .collect();
        let extent = polygon_in_world
            .iter()
            .flat_map(|p| [*p, p + up.into_inner() * height])
            .map(|p| Aabb::new(p, p))
            .reduce(|a, b| a.union(&b));
        let new_region = RoomRegion { polygon_in_world, area_m2: region.area_m2 };
        let id = match kept.get(&r) {
            Some(&id) => {
                let differs = graph.room(id).is_some_and(|room| {
                    room.room_type != types[r]
                        || room.region.as_ref() != Some(&new_region)
                        || room.extent != extent
                        || room.floor != floor
                });
                if differs && let Some(room) = graph.room_mut(id) {
                    room.room_type.clone_from(&types[r]);
                    room.region = Some(new_region);
                    room.extent = extent;
                    room.floor = floor;
                }
                id
            }
            None => {
                let mut node = RoomNode::new(&types[r]);
                node.region = Some(new_region);
                node.extent = extent;
                node.floor = floor;
                laid.added += 1;
                graph.try_insert_room(node)?
            }
        };
        ids.push(id);
    }
    Ok(ids)
}

/// Grid coordinates clamped into the plan.
fn clamp_into(plan: &FloorPlan, (i, j): (i32, i32)) -> (i32, i32) {
    let (w, h) = (plan.width as i32, plan.height as i32);
    (i.clamp(plan.origin.0, plan.origin.0 + w - 1), j.clamp(plan.origin.1, plan.origin.1 + h - 1))
}

/// The region holding most floor cells of a box's footprint, `None` over no floor cell.
fn footprint_region(seg: &Segmentation, frame: &PlanFrame, bbox: &Aabb) -> Option<usize> {
    if !bbox.min.iter().chain(bbox.max.iter()).all(|v| v.is_finite()) {
        return None;
    }
    let (lo, hi) = frame.footprint(bbox);
    let (a, b) = (clamp_into(&seg.plan, frame.cell(lo)), clamp_into(&seg.plan, frame.cell(hi)));
    let span = (i64::from(b.0) - i64::from(a.0)).max(i64::from(b.1) - i64::from(a.1)).max(1);
    let step = (span / MAX_FOOTPRINT_SIDE_CELLS + 1) as usize;
    let mut counts: BTreeMap<usize, usize> = BTreeMap::new();
    for i in (a.0..=b.0).step_by(step) {
        for j in (a.1..=b.1).step_by(step) {
            if let Some(r) = seg.plan.index_of((i, j)).and_then(|c| seg.labels[c]) {
                *counts.entry(r).or_default() += 1;
            }
        }
    }
    counts.into_iter().max_by(|x, y| x.1.cmp(&y.1).then(y.0.cmp(&x.0))).map(|(r, _)| r)
}

/// For each region, the old room whose id it keeps (see the module docs).
fn keep_ids(
    graph: &SceneGraph,
    seg: &Segmentation,
    frame: &PlanFrame,
    on_storey: impl Fn(&RoomNode) -> bool,
) -> BTreeMap<usize, RoomId> {
    // Each old room of the storey as a test on a horizontal point.
    let shapes: Vec<(RoomId, Shape)> = graph
        .rooms()
        .filter(|(_, room)| on_storey(room))
        .filter_map(|(id, room)| {
            if let Some(region) = &room.region {
                let ring: Vec<[f64; 2]> =
                    region.polygon_in_world.iter().map(|p| frame.horizontal(p)).collect();
                return Some((id, Shape::Polygon(ring)));
            }
            let (lo, hi) = frame.footprint(&room.extent?);
            Some((id, Shape::Rect(lo, hi)))
        })
        .collect();
    let mut overlaps: Vec<(usize, usize, RoomId)> = Vec::new();
    let bounds: Vec<([f64; 2], [f64; 2])> = shapes.iter().map(|(_, s)| s.bounds()).collect();
    for (r, region) in seg.regions.iter().enumerate() {
        let (mut lo, mut hi) = ([f64::INFINITY; 2], [f64::NEG_INFINITY; 2]);
        for &c in &region.cells {
            let p = frame.centre(seg.plan.coords_of(c));
            lo = [lo[0].min(p[0]), lo[1].min(p[1])];
            hi = [hi[0].max(p[0]), hi[1].max(p[1])];
        }
        for ((id, shape), (slo, shi)) in shapes.iter().zip(&bounds) {
            if slo[0] > hi[0] || slo[1] > hi[1] || shi[0] < lo[0] || shi[1] < lo[1] {
                continue;
            }
            let n =
                region.cells.iter().filter(|&&c| shape.holds(frame.centre(seg.plan.coords_of(c)))).count();
            if n as f64 >= KEEP_ID_SHARE * region.cells.len() as f64 && n > 0 {
                overlaps.push((n, r, *id));
            }
        }
    }
    overlaps.sort_by(|a, b| b.0.cmp(&a.0).then(a.1.cmp(&b.1)).then(a.2.cmp(&b.2)));
    let mut kept = BTreeMap::new();
    let mut used = BTreeSet::new();
    for (_, r, id) in overlaps {
        if !kept.contains_key(&r) && used.insert(id) {
            kept.insert(r, id);
        }
    }
    kept
}

/// An old room's footprint in the plan's horizontal frame.
enum Shape {
    Polygon(Vec<[f64; 2]>),
    Rect([f64; 2], [f64; 2]),
}

impl Shape {
    /// The bounding rectangle.
    fn bounds(&self) -> ([f64; 2], [f64; 2]) {
        match self {
            Self::Rect(lo, hi) => (*lo, *hi),
            Self::Polygon(ring) => {
                ring.iter().fold(([f64::INFINITY; 2], [f64::NEG_INFINITY; 2]), |(lo, hi), p| {
                    ([lo[0].min(p[0]), lo[1].min(p[1])], [hi[0].max(p[0]), hi[1].max(p[1])])
                })
            }
        }
    }

    fn holds(&self, p: [f64; 2]) -> bool {
        match self {
            Self::Rect(lo, hi) => p[0] >= lo[0] && p[0] <= hi[0] && p[1] >= lo[1] && p[1] <= hi[1],
            Self::Polygon(ring) => point_in_polygon(ring, p),
        }
    }
}

/// Numbers the rooms of each type 1, 2, ... in id order (only rooms whose number changes are
/// touched).
pub(crate) fn number_instances(graph: &mut SceneGraph) {
    let mut next: BTreeMap<String, u32> = BTreeMap::new();
    let plan: Vec<(RoomId, u32)> = graph
        .rooms()
        .map(|(id, r)| {
            let n = next.entry(r.room_type.clone()).or_insert(0);
            *n += 1;
            (id, *n)
        })
        .collect();
    for (id, n) in plan {
        if graph.room(id).is_some_and(|r| r.instance != Some(n))
            && let Some(r) = graph.room_mut(id)
        {
            r.instance = Some(n);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use zing3d_geometry::PointCloud;
    use zing3d_graph::{GraphConfig, ObjectNode};

    /// The plan of a single storey.
    fn one(floor: Traversability, ceiling_m: Option<f64>) -> Vec<StoreyPlan> {
        vec![StoreyPlan { floor, ceiling_m }]
    }

    /// Two 4 m x 4 m rooms side by side along x at 0.1 m, a 0.9 m door in the wall between them;
    /// `east_seen` says whether the east room was seen yet.
    fn floor(east_seen: bool) -> Traversability {
        let mut cells = BTreeMap::new();
        for j in -1..=40 {
            for i in -1..=81 {
                let wall = i == -1 || i == 81 || j == -1 || j == 40 || (i == 40 && !(15..24).contains(&j));
                if i > 40 && !east_seen {
                    continue;
                }
                cells.insert((i, j), !wall);
            }
        }
        Traversability { cell_m: 0.1, floor_m: 0.0, gravity_from_world: Rotation3::identity(), cells }
    }

    fn object(g: &mut SceneGraph, label: &str, x: f32, y: f32) -> ObjectId {
        let up = g.config().world_up;
        let cloud = PointCloud::from_points(
            (0..20u8).map(|k| Point3::new(x + f32::from(k) * 0.01, y, 0.5)).collect(),
        );
        g.insert_object(ObjectNode::from_cloud(label, cloud, up).unwrap())
    }

    #[test]
    fn regions_become_rooms_whose_ids_survive_growth() {
        let cfg = RoomConfig::default();
        let mut g = SceneGraph::new(GraphConfig::default()).unwrap();
        let mut votes = RoomVotes::default();
        let sofa = object(&mut g, "sofa", 2.0, 2.0);
        votes.vote_object(sofa, "Living room");
        votes.cameras.push(CameraVote { position: [1.0, 1.0, 1.2], room_type: "living room".into() });
        let first = lay_out_rooms(&mut g, &one(floor(false), Some(2.6)), &[], &votes, &cfg).unwrap().unwrap();
        assert_eq!((first.rooms, first.doorways, first.added), (1, 0, 1));
        let (living, room) = g.rooms().next().map(|(id, r)| (id, r.clone())).unwrap();
        assert_eq!(room.name(), "living room #1");
        let region = room.region.unwrap();
        assert!((region.area_m2 - 16.0).abs() < 1.0, "area {}", region.area_m2);
        assert_eq!(g.object(sofa).unwrap().room(), Some(living));

        // The east room comes into view with a bed in it; the cameras walk over.
        let bed = object(&mut g, "bed", 6.0, 2.0);
        votes.vote_object(bed, "bedroom");
        votes.cameras.push(CameraVote { position: [6.0, 1.0, 1.2], room_type: "bedroom".into() });
        let second = lay_out_rooms(&mut g, &one(floor(true), Some(2.6)), &[], &votes, &cfg).unwrap().unwrap();
        assert_eq!((second.rooms, second.doorways, second.added, second.removed), (2, 1, 1, 0));
        assert_eq!(g.object(sofa).unwrap().room(), Some(living), "the living room keeps its id");
        let bedroom = g.object(bed).unwrap().room().unwrap();
        assert_ne!(bedroom, living);
        assert_eq!(g.room(bedroom).unwrap().name(), "bedroom #1");
        let door = g.doorway(living, bedroom).copied().unwrap();
        assert!(
            (door.position_in_world.x - 4.05).abs() < 0.2 && (door.position_in_world.y - 1.95).abs() < 0.3
        );
        assert!((door.width_m - 1.0).abs() < 0.2, "width {}", door.width_m);
        assert_eq!(g.room_adjacency(living, bedroom), Some(1));

        // The same map again changes nothing.
        let _ = g.drain_changes();
        lay_out_rooms(&mut g, &one(floor(true), Some(2.6)), &[], &votes, &cfg).unwrap().unwrap();
        assert!(g.drain_changes().is_empty());
    }

    #[test]
    fn a_region_without_votes_keeps_its_type_or_is_unknown_and_the_vlm_rooms_give_way() {
        let cfg = RoomConfig::default();
        let mut g = SceneGraph::new(GraphConfig::default()).unwrap();
        // Rooms the VLM rules made before the floor was seen: one overlaps the west room.
        let hall = g.insert_room(
            RoomNode::new("hallway")
                .with_instance(1)
                .with_extent(Aabb::new(Point3::new(0.0, 0.0, 0.0), Point3::new(3.0, 3.0, 2.0))),
        );
        let far = g.insert_room(RoomNode::new("office").with_instance(1));
        let lay = lay_out_rooms(&mut g, &one(floor(true), None), &[], &RoomVotes::default(), &cfg)
            .unwrap()
            .unwrap();
        assert_eq!((lay.rooms, lay.removed), (2, 1));
        assert!(g.contains_room(hall) && !g.contains_room(far));
        // Without votes the kept room keeps its type (a state from before votes were kept); the new
        // one is unknown.
        let names: Vec<String> = g.rooms().map(|(_, r)| r.name()).collect();
        assert_eq!(names, ["hallway #1", "unknown #1"]);
        assert_eq!(g.room(hall).unwrap().room_type, "hallway");
        // An empty plan lays out nothing.
        let empty = Traversability {
            cell_m: 0.1,
            floor_m: 0.0,
            gravity_from_world: Rotation3::identity(),
            cells: BTreeMap::new(),
        };
        assert!(
            lay_out_rooms(&mut g, &one(empty, None), &[], &RoomVotes::default(), &cfg).unwrap().is_none()
        );
    }
}
