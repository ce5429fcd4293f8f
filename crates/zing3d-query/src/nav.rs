//! What a query plans on: the map inflated by the robot's radius, the start cell near the pose, the
//! path distances from it, and the map's horizontal frame.

use std::collections::HashMap;

use zing3d_geometry::nalgebra::Point3;
use zing3d_graph::{ObjectId, SceneGraph};

use crate::map::CellIndex;
use crate::{OccupancyMap, QueryOptions};

/// The planning state of a query.
#[derive(Debug)]
pub(crate) struct Nav {
    /// The map inflated by the robot's radius.
    pub(crate) free: Option<OccupancyMap>,
    /// Its horizontal frame.
    pub(crate) plane: Option<Plane>,
    /// Path distances (and predecessors) from the start cell, with a pose and a map.
    pub(crate) reached: Option<HashMap<CellIndex, (CellIndex, f64)>>,
    /// How far the start cell is from the pose, metres (along the way over the stairs on another
    /// storey than the pose's).
    pub(crate) start_offset_m: f64,
    /// On another storey than the pose's: the way there (the start is where it arrives).
    pub(crate) route: Option<crate::floors::Route>,
}

impl Nav {
    /// The map inflated, the start cell (the free cell nearest the pose: the floor right under a
    /// camera is rarely in its view) and the distances from it; what fails is a warning.
    pub(crate) fn new(
        map: Option<&OccupancyMap>,
        pose: Option<&Point3<f64>>,
        options: &QueryOptions,
        warnings: &mut Vec<String>,
    ) -> Self {
        let free = map.map(|m| m.inflated(options.robot_radius_m));
        let plane = free.as_ref().map(Plane::new);
        let mut start_offset_m = 0.0;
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
        Self { free, plane, reached, start_offset_m, route: None }
    }

    /// Path distance from the pose to an object: to the nearest reached cell within reach of its box
    /// (over the stairs on another storey than the pose's).
    pub(crate) fn path_distance(
        &self,
        graph: &SceneGraph,
        id: ObjectId,
        options: &QueryOptions,
    ) -> Option<f64> {
        let (m, r) = (self.free.as_ref()?, self.reached.as_ref()?);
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
        let before = if self.route.is_some() { self.start_offset_m } else { 0.0 };
        best.map(|d| d + before)
    }

    /// The path from the start to a reached cell, world frame, a point per cell (after the way over
    /// the stairs on another storey than the pose's).
    pub(crate) fn path_to(&self, cell: CellIndex) -> Vec<[f64; 3]> {
        let (Some(m), Some(r)) = (&self.free, &self.reached) else { return Vec::new() };
        let mut path = self.route.as_ref().map(|r| r.points.clone()).unwrap_or_default();
        path.extend(OccupancyMap::path_to(r, cell).iter().map(|c| m.centre_of(*c)).map(|p| [p.x, p.y, p.z]));
        path
    }

    /// The storeys of the path when it changes storey, and the flights it takes.
    pub(crate) fn floors_on_path(&self) -> (Vec<u32>, Vec<crate::floors::StairOnPath>) {
        self.route.as_ref().map(|r| (r.floors.clone(), r.stairs.clone())).unwrap_or_default()
    }
}

/// Horizontal distance of two map-frame points.
pub(crate) fn planar(a: [f64; 2], b: [f64; 2]) -> f64 {
    (a[0] - b[0]).hypot(a[1] - b[1])
}

/// A line of sight to the goal ends this close to its box, metres: what stands there is what the goal
/// rests on or leans against, seen over from a robot's height.
pub(crate) const SUPPORT_MARGIN_M: f64 = 0.3;

/// Weight of the distance to the goal against path length when choosing the target.
pub(crate) const CLOSENESS_WEIGHT: f64 = 2.0;

/// The map's horizontal frame, with its rotation computed once per query.
#[derive(Debug)]
pub(crate) struct Plane {
    gravity_from_world: zing3d_geometry::nalgebra::Rotation3<f64>,
    origin: [f64; 2],
    resolution_m: f64,
}

impl Plane {
    pub(crate) fn new(m: &OccupancyMap) -> Self {
        Self { gravity_from_world: m.gravity_from_world(), origin: m.origin, resolution_m: m.resolution_m }
    }

    pub(crate) fn map_frame(&self, p: &Point3<f64>) -> zing3d_geometry::nalgebra::Vector3<f64> {
        self.gravity_from_world * p.coords
    }

    pub(crate) fn xy(&self, p: &Point3<f64>) -> [f64; 2] {
        let g = self.map_frame(p);
        [g.x, g.y]
    }

    /// The centre of a cell, map frame.
    pub(crate) fn cell_xy(&self, (i, j): (usize, usize)) -> [f64; 2] {
        [
            self.origin[0] + (i as f64 + 0.5) * self.resolution_m,
            self.origin[1] + (j as f64 + 0.5) * self.resolution_m,
        ]
    }

    /// An object's box seen from above: `[x0, y0, x1, y1]` in the map frame.
    pub(crate) fn footprint(&self, o: &zing3d_graph::ObjectNode) -> [f64; 4] {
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
    pub(crate) fn vertical_span(&self, o: &zing3d_graph::ObjectNode) -> (f64, f64) {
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
pub(crate) fn distance_to_rect(r: &[f64; 4], q: [f64; 2]) -> f64 {
    let dx = (r[0] - q[0]).max(0.0).max(q[0] - r[2]);
    let dy = (r[1] - q[1]).max(0.0).max(q[1] - r[3]);
    dx.hypot(dy)
}

/// Half the object's box diagonal, metres.
pub(crate) fn object_radius(o: &zing3d_graph::ObjectNode) -> f64 {
    let e = o.bbox().extent();
    0.5 * (e.x * e.x + e.y * e.y + e.z * e.z).sqrt()
}
