//! Where rooms are on the floor: a room's region (its floor outline) when the graph has one, its
//! extent's footprint otherwise, in the gravity frame of the graph (`x`, `y` of
//! `WorldUp::gravity_from_world`). The one point-in-polygon test of the query layer is here.
//!
//! With a floor layer a point's room is one of its storey's rooms (storeys' regions overlap seen from
//! above): a point's storey is the highest floor at most [`crate::floors::ON_FLOOR_M`] above it, an
//! object's its room's or the one under its box ([`crate::floors`]); a room of no known storey is on
//! every storey.

use zing3d_geometry::nalgebra::{Point3, Rotation3};
pub use zing3d_geometry::point_in_polygon;
use zing3d_graph::{ObjectId, RoomId, RoomNode, SceneGraph};

/// A room's floor seen from above, gravity frame, metres.
#[derive(Debug, Clone, PartialEq)]
pub enum Area {
    /// The room's region: its outline, counter-clockwise, no repeated first point.
    Region(Vec<[f64; 2]>),
    /// The footprint of the room's extent `[x0, y0, x1, y1]` (no region known).
    Extent([f64; 4]),
}

impl Area {
    /// Whether the point lies inside (on the boundary counts as inside for an extent).
    pub fn contains(&self, q: [f64; 2]) -> bool {
        match self {
            Self::Region(p) => point_in_polygon(p, q),
            Self::Extent(r) => q[0] >= r[0] && q[0] <= r[2] && q[1] >= r[1] && q[1] <= r[3],
        }
    }

    /// How far inside the point is: its distance to the boundary, negative outside, metres.
    pub fn depth(&self, q: [f64; 2]) -> f64 {
        let d = match self {
            Self::Region(p) => {
                let n = p.len();
                (0..n).map(|i| distance_to_segment(q, p[i], p[(i + 1) % n])).fold(f64::INFINITY, f64::min)
            }
            Self::Extent(r) => {
                let inside = (q[0] - r[0]).min(r[2] - q[0]).min(q[1] - r[1]).min(r[3] - q[1]);
                if inside >= 0.0 {
                    inside
                } else {
                    let dx = (r[0] - q[0]).max(0.0).max(q[0] - r[2]);
                    let dy = (r[1] - q[1]).max(0.0).max(q[1] - r[3]);
                    dx.hypot(dy)
                }
            }
        };
        if self.contains(q) { d } else { -d }
    }

    /// The area's centre: the centroid of the outline (its vertices' mean for a degenerate one), the
    /// middle of the extent.
    pub fn centre(&self) -> [f64; 2] {
        match self {
            Self::Extent(r) => [(r[0] + r[2]) / 2.0, (r[1] + r[3]) / 2.0],
            Self::Region(p) => {
                let n = p.len();
                let (mut a, mut cx, mut cy) = (0.0, 0.0, 0.0);
                for i in 0..n {
                    let (u, v) = (p[i], p[(i + 1) % n]);
                    let cross = u[0] * v[1] - v[0] * u[1];
                    a += cross;
                    cx += (u[0] + v[0]) * cross;
                    cy += (u[1] + v[1]) * cross;
                }
                if a.abs() > 1e-9 {
                    [cx / (3.0 * a), cy / (3.0 * a)]
                } else {
                    let m = p.iter().fold([0.0, 0.0], |s, q| [s[0] + q[0], s[1] + q[1]]);
                    [m[0] / n.max(1) as f64, m[1] / n.max(1) as f64]
                }
            }
        }
    }

    /// Whether this is a region (an outline), not an extent's footprint.
    pub fn is_region(&self) -> bool {
        matches!(self, Self::Region(_))
    }
}

fn distance_to_segment(q: [f64; 2], a: [f64; 2], b: [f64; 2]) -> f64 {
    let (dx, dy) = (b[0] - a[0], b[1] - a[1]);
    let len2 = dx * dx + dy * dy;
    let t = if len2 > 0.0 { (((q[0] - a[0]) * dx + (q[1] - a[1]) * dy) / len2).clamp(0.0, 1.0) } else { 0.0 };
    (q[0] - a[0] - t * dx).hypot(q[1] - a[1] - t * dy)
}

/// The graph's rooms on the floor, with the graph's gravity frame.
#[derive(Debug, Clone)]
pub struct RoomAreas {
    gravity_from_world: Rotation3<f64>,
    /// Each room with an area, in id order.
    pub rooms: Vec<(RoomId, Area)>,
    /// The graph's storeys (none without a floor layer).
    floors: Vec<zing3d_graph::FloorNode>,
    /// Each room's storey, where known, as `rooms`.
    storeys: Vec<Option<u32>>,
}

impl RoomAreas {
    /// The areas of a graph's rooms: regions where known, extents' footprints otherwise; rooms with
    /// neither are left out.
    pub fn new(graph: &SceneGraph) -> Self {
        let gravity_from_world = graph.config().world_up.gravity_from_world();
        let xy = |p: &Point3<f64>| {
            let g = gravity_from_world * p.coords;
            [g.x, g.y]
        };
        let rooms = graph
            .rooms()
            .filter_map(|(id, r)| {
                let area = match (&r.region, &r.extent) {
                    (Some(region), _) if region.polygon_in_world.len() >= 3 => {
                        Area::Region(region.polygon_in_world.iter().map(xy).collect())
                    }
                    (_, Some(e)) => {
                        let mut f = [f64::INFINITY, f64::INFINITY, f64::NEG_INFINITY, f64::NEG_INFINITY];
                        for c in e.corners() {
                            let [u, v] = xy(&c);
                            f = [f[0].min(u), f[1].min(v), f[2].max(u), f[3].max(v)];
                        }
                        Area::Extent(f)
                    }
                    _ => return None,
                };
                Some((id, area))
            })
            .collect::<Vec<_>>();
        let storeys = rooms.iter().map(|(id, _)| crate::floors::room_storey(graph, *id)).collect();
        Self { gravity_from_world, rooms, floors: graph.floors().to_vec(), storeys }
    }

    /// A world point in the gravity frame, seen from above.
    pub fn xy(&self, point_in_world: &Point3<f64>) -> [f64; 2] {
        let g = self.gravity_from_world * point_in_world.coords;
        [g.x, g.y]
    }

    /// The area of a room, if it has one.
    pub fn area(&self, id: RoomId) -> Option<&Area> {
        self.rooms.iter().find(|(r, _)| *r == id).map(|(_, a)| a)
    }

    /// Whether two rooms may share a storey (one of them has none known, or they have the same).
    pub(crate) fn same_storey(&self, a: RoomId, b: RoomId) -> bool {
        let of = |id| self.rooms.iter().position(|(r, _)| *r == id).and_then(|k| self.storeys[k]);
        let (x, y) = (of(a), of(b));
        x.is_none() || y.is_none() || x == y
    }

    /// Whether any room has a region.
    pub fn has_regions(&self) -> bool {
        self.rooms.iter().any(|(_, a)| a.is_region())
    }

    /// The room holding a point: the room whose region holds it; with `extents`, also a room whose
    /// extent holds it (the one it lies deepest in: extents overlap).
    /// With a floor layer, of the point's storey.
    pub fn room_at(&self, point_in_world: &Point3<f64>, extents: bool) -> Option<RoomId> {
        let up = (self.gravity_from_world * point_in_world.coords).z;
        let storey = crate::floors::storey_below(&self.floors, up, -crate::floors::ON_FLOOR_M);
        self.room_on(point_in_world, extents, storey)
    }

    /// [`RoomAreas::room_at`] among the rooms of a storey (all without one).
    fn room_on(&self, point_in_world: &Point3<f64>, extents: bool, storey: Option<u32>) -> Option<RoomId> {
        let q = self.xy(point_in_world);
        let on = |k: usize| storey.is_none() || self.storeys[k].is_none() || self.storeys[k] == storey;
        let rooms = || self.rooms.iter().enumerate().filter(|(k, _)| on(*k)).map(|(_, r)| r);
        if let Some((id, _)) = rooms().find(|(_, a)| a.is_region() && a.contains(q)) {
            return Some(*id);
        }
        if !extents {
            return None;
        }
        rooms()
            .filter(|(_, a)| !a.is_region() && a.contains(q))
            .max_by(|a, b| a.1.depth(q).total_cmp(&b.1.depth(q)))
            .map(|(id, _)| *id)
    }

    /// An object's room: the room whose region holds its centroid, else the room the graph places it in.
    pub fn object_room(&self, graph: &SceneGraph, id: ObjectId) -> Option<RoomId> {
        let o = graph.object(id)?;
        let storey = crate::floors::object_storey(graph, id);
        self.room_on(&o.centroid(), false, storey).or_else(|| o.room())
    }
}

/// A room path's runs shorter than this are left out of `rooms_on_path` (a path grazing the corner of
/// an extent), metres; the first and the last run are always kept.
pub const MIN_ROOM_RUN_M: f64 = 0.3;

/// The rooms a path passes through, in order: each point's room (its region's, else the extent it
/// lies deepest in), runs shorter than [`MIN_ROOM_RUN_M`] in the middle left out.
pub fn rooms_on_path(areas: &RoomAreas, graph: &SceneGraph, path: &[[f64; 3]], step_m: f64) -> Vec<String> {
    let mut runs: Vec<(RoomId, usize)> = Vec::new();
    for p in path {
        let Some(room) = areas.room_at(&Point3::new(p[0], p[1], p[2]), true) else { continue };
        match runs.last_mut() {
            Some((r, n)) if *r == room => *n += 1,
            _ => runs.push((room, 1)),
        }
    }
    let last = runs.len().saturating_sub(1);
    let min_cells = (MIN_ROOM_RUN_M / step_m.max(1e-6)).ceil() as usize;
    let mut out: Vec<RoomId> = Vec::new();
    for (k, (room, n)) in runs.into_iter().enumerate() {
        if (k == 0 || k == last || n >= min_cells) && out.last() != Some(&room) {
            out.push(room);
        }
    }
    out.into_iter().filter_map(|id| graph.room(id).map(RoomNode::name)).collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn points_in_an_l_shaped_outline() {
        // An L: a 4 x 2 m bar with a 2 x 2 m arm up on the left.
        let l = [[0.0, 0.0], [4.0, 0.0], [4.0, 2.0], [2.0, 2.0], [2.0, 4.0], [0.0, 4.0]];
        assert!(point_in_polygon(&l, [1.0, 1.0]) && point_in_polygon(&l, [1.0, 3.5]));
        assert!(point_in_polygon(&l, [3.5, 1.5]));
        assert!(!point_in_polygon(&l, [3.0, 3.0]), "the notch is outside");
        assert!(!point_in_polygon(&l, [-0.1, 1.0]) && !point_in_polygon(&l, [5.0, 1.0]));
        let mut cw = l;
        cw.reverse();
        assert!(point_in_polygon(&cw, [1.0, 3.5]) && !point_in_polygon(&cw, [3.0, 3.0]));
        let a = Area::Region(l.to_vec());
        assert!((a.depth([1.0, 1.0]) - 1.0).abs() < 1e-9);
        assert!((a.depth([3.0, 3.0]) + 1.0).abs() < 1e-9, "{}", a.depth([3.0, 3.0]));
        // The L's centroid: area 12 (8 + 4), moments of the bar and the arm.
        let c = a.centre();
        assert!((c[0] - (8.0 * 2.0 + 4.0 * 1.0) / 12.0).abs() < 1e-9, "{c:?}");
        assert!((c[1] - (8.0 * 1.0 + 4.0 * 3.0) / 12.0).abs() < 1e-9, "{c:?}");
        let e = Area::Extent([0.0, 0.0, 2.0, 1.0]);
        assert!((e.depth([1.0, 0.5]) - 0.5).abs() < 1e-9 && (e.depth([3.0, 0.5]) + 1.0).abs() < 1e-9);
    }
}
