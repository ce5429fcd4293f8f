//! Queries across storeys: one map per storey, the storey of the robot and of the goal, and a path
//! over the stairs when they differ.
//!
//! - Maps: a query takes one map or one per storey ([`FloorMaps`]). With a floor layer
//!   ([`SceneGraph::floors`]) each map belongs to the storey whose height is nearest its `floor_m`,
//!   within [`MAP_MATCH_M`]; a map matching none is ignored, with a warning. Without one the first map
//!   is the map, as before floors.
//! - Storeys: the robot's is the highest floor at least [`POSE_ABOVE_FLOOR_M`] below the pose (the
//!   lowest when none is); an object's is its room's, else the highest floor at most
//!   [`ON_FLOOR_M`] above its box's bottom; a room's is its `floor`, else the storey its region (or
//!   its extent's bottom) lies on.
//! - Same storey: the query plans on that storey's map as with one map.
//! - Another storey: the stairs joining them, the shortest way (Dijkstra over the stairs' ends, the
//!   walks between them on each storey's map, the flights' straight lengths): on the robot's storey
//!   from the start cell to the reachable cell nearest the stair's foot (its head, going down), the
//!   flight (its two ends are path points), then on the next storey from the other end, and so on;
//!   on the goal's storey the target is chosen by path from where the path arrives. Path distances
//!   of objects on another storey (the kept set, "the nearest") are the same walk.
//! - When no stairs join the storeys, or a storey on the way has no map, or a stair's end is not
//!   reachable: the goal (and a target on its storey's map, nearest the goal) with no path, and a
//!   warning.

use std::cell::OnceCell;

use serde::{Deserialize, Serialize};
use zing3d_geometry::nalgebra::Point3;
use zing3d_graph::{FloorNode, ObjectId, RoomId, SceneGraph, Stair};

use crate::map::CellIndex;
use crate::nav::{Nav, planar};
use crate::{OccupancyMap, QueryOptions};

/// A map belongs to the storey whose height is within this of its `floor_m`, metres.
pub const MAP_MATCH_M: f64 = 0.5;
/// A pose (a camera, a robot) is at least this far above its storey's floor, metres.
pub const POSE_ABOVE_FLOOR_M: f64 = 0.2;
/// A point on a floor (a box's bottom, a region's outline, a path point) may lie this far above or
/// below it, metres.
pub const ON_FLOOR_M: f64 = 0.3;

/// The maps a query plans on: none, one, or one per storey.
#[derive(Debug, Clone, Default)]
pub struct FloorMaps<'a> {
    maps: Vec<&'a OccupancyMap>,
}

impl<'a> FloorMaps<'a> {
    /// Maps of storeys, in any order (each is matched to a storey by its `floor_m`).
    pub fn new(maps: impl IntoIterator<Item = &'a OccupancyMap>) -> Self {
        Self { maps: maps.into_iter().collect() }
    }

    /// The maps given.
    pub fn maps(&self) -> &[&'a OccupancyMap] {
        &self.maps
    }
}

impl<'a> From<Option<&'a OccupancyMap>> for FloorMaps<'a> {
    fn from(map: Option<&'a OccupancyMap>) -> Self {
        Self::new(map)
    }
}

impl<'a> From<&'a OccupancyMap> for FloorMaps<'a> {
    fn from(map: &'a OccupancyMap) -> Self {
        Self::new([map])
    }
}

impl<'a> From<&'a [OccupancyMap]> for FloorMaps<'a> {
    fn from(maps: &'a [OccupancyMap]) -> Self {
        Self::new(maps)
    }
}

impl<'a> From<&'a Vec<OccupancyMap>> for FloorMaps<'a> {
    fn from(maps: &'a Vec<OccupancyMap>) -> Self {
        Self::new(maps)
    }
}

impl<'a> From<Vec<&'a OccupancyMap>> for FloorMaps<'a> {
    fn from(maps: Vec<&'a OccupancyMap>) -> Self {
        Self { maps }
    }
}

/// A flight of stairs a path takes.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct StairOnPath {
    /// The storey it leaves.
    pub from_floor: u32,
    /// The storey it arrives on.
    pub to_floor: u32,
    /// Where the path enters it (the foot going up, the head going down), world frame.
    pub start: [f64; 3],
    /// Where it leaves it, world frame.
    pub end: [f64; 3],
    /// The flight's straight length, metres (counted in `path_length_m`).
    pub length_m: f64,
}

/// The path before the goal's storey: the walks and flights from the pose to the last stair's end.
#[derive(Debug, Clone, Default, PartialEq)]
pub(crate) struct Route {
    /// Its points, world frame (the last is the end of the last flight).
    pub(crate) points: Vec<[f64; 3]>,
    /// Its length from the pose, metres.
    pub(crate) length_m: f64,
    /// The storeys, in order.
    pub(crate) floors: Vec<u32>,
    /// The flights, in order.
    pub(crate) stairs: Vec<StairOnPath>,
}

/// A storey's height of a world point along up.
fn up_of(graph: &SceneGraph, p: &Point3<f64>) -> f64 {
    graph.config().world_up.height_of(&p.coords)
}

/// The highest storey at most `up - above_m` high; the lowest when none is (none without a layer).
pub(crate) fn storey_below(floors: &[FloorNode], up: f64, above_m: f64) -> Option<u32> {
    let heights: Vec<f64> = floors.iter().map(|f| f.height_m).collect();
    let k = zing3d_geometry::storey_of_height(&heights, up, above_m);
    floors.get(k).map(|f| f.index)
}

/// The storey nearest a height, within [`MAP_MATCH_M`].
fn storey_at(floors: &[FloorNode], height: f64) -> Option<u32> {
    floors
        .iter()
        .map(|f| ((f.height_m - height).abs(), f.index))
        .filter(|(d, _)| *d <= MAP_MATCH_M)
        .min_by(|a, b| a.0.total_cmp(&b.0))
        .map(|(_, k)| k)
}

/// The robot's storey at a pose (see the module docs).
pub(crate) fn pose_storey(graph: &SceneGraph, pose: &Point3<f64>) -> Option<u32> {
    storey_below(graph.floors(), up_of(graph, pose), POSE_ABOVE_FLOOR_M)
}

/// A room's storey: its `floor`, else the storey its region's outline (or its extent's bottom) is on.
pub(crate) fn room_storey(graph: &SceneGraph, id: RoomId) -> Option<u32> {
    let floors = graph.floors();
    let r = graph.room(id)?;
    if floors.is_empty() {
        return None;
    }
    if let Some(k) = r.floor.filter(|k| (*k as usize) < floors.len()) {
        return Some(k);
    }
    let heights: Vec<f64> = match (&r.region, &r.extent) {
        (Some(region), _) if !region.polygon_in_world.is_empty() => {
            region.polygon_in_world.iter().map(|p| up_of(graph, p)).collect()
        }
        (_, Some(e)) => {
            vec![e.corners().iter().map(|p| up_of(graph, p)).fold(f64::INFINITY, f64::min)]
        }
        _ => return None,
    };
    storey_at(floors, heights.iter().sum::<f64>() / heights.len() as f64)
}

/// An object's storey: its room's, else the storey under its box's bottom.
pub(crate) fn object_storey(graph: &SceneGraph, id: ObjectId) -> Option<u32> {
    let o = graph.object(id)?;
    if graph.floors().is_empty() {
        return None;
    }
    if let Some(k) = o.room().and_then(|r| room_storey(graph, r)) {
        return Some(k);
    }
    let bottom = o.bbox().corners().iter().map(|p| up_of(graph, p)).fold(f64::INFINITY, f64::min);
    storey_below(graph.floors(), bottom, -ON_FLOOR_M)
}

/// A storey's planning state, built when first asked for.
#[derive(Debug)]
pub(crate) struct StoreyNav {
    pub(crate) nav: Nav,
    /// What a goal on this storey should be warned of (the way there failed).
    pub(crate) warnings: Vec<String>,
}

/// The planning state of a query: the maps matched to storeys, the robot's storey and the planning
/// state on it (`base`), and that of each other storey, built when first asked for.
#[derive(Debug)]
pub(crate) struct Planner<'a> {
    graph: &'a SceneGraph,
    options: QueryOptions,
    pose: Option<Point3<f64>>,
    /// Whether the graph has a floor layer.
    layered: bool,
    /// The map of each storey (one entry, the map, without a floor layer).
    maps: Vec<Option<&'a OccupancyMap>>,
    /// The robot's storey (with a pose and a floor layer; storey 0 with none but a pose).
    robot: Option<u32>,
    /// The planning state on the robot's storey: from the pose, as with one map.
    pub(crate) base: Nav,
    others: Vec<OnceCell<StoreyNav>>,
}

impl<'a> Planner<'a> {
    /// The maps matched to the storeys, the robot's storey, and the planning state on it.
    pub(crate) fn new(
        graph: &'a SceneGraph,
        maps: FloorMaps<'a>,
        pose: Option<&Point3<f64>>,
        options: &QueryOptions,
        warnings: &mut Vec<String>,
    ) -> Self {
        let floors = graph.floors();
        let layered = !floors.is_empty();
        let mut per: Vec<Option<&OccupancyMap>> = vec![None; floors.len().max(1)];
        if !layered {
            per[0] = maps.maps.first().copied();
            if maps.maps.len() > 1 {
                warnings.push(format!(
                    "the graph has no floor layer: the first of the {} maps is used",
                    maps.maps.len()
                ));
            }
        }
        for m in maps.maps.iter().filter(|_| layered) {
            match storey_at(floors, m.floor_m) {
                Some(k) if per[k as usize].is_none() => per[k as usize] = Some(m),
                Some(k) => warnings.push(format!("two maps of floor {k}: the first is used")),
                None => {
                    let heights: Vec<String> = floors.iter().map(|f| format!("{:.2}", f.height_m)).collect();
                    warnings.push(format!(
                        "a map's floor at {:.2} m matches no storey (floors at {} m): it is ignored",
                        m.floor_m,
                        heights.join(", ")
                    ));
                }
            }
        }
        let robot = pose.and_then(|p| pose_storey(graph, p));
        let base_map = if layered {
            match robot {
                Some(k) => per[k as usize],
                // Without a pose nothing starts anywhere: the base is the lowest mapped storey.
                None => per.iter().flatten().next().copied(),
            }
        } else {
            per[0]
        };
        if let (true, Some(k), None) = (layered, robot, base_map)
            && per.iter().any(Option::is_some)
        {
            warnings.push(format!("no map of floor {k}, the robot's: no path from the pose"));
        }
        let base = Nav::new(base_map, pose, options, warnings);
        let others = (0..per.len()).map(|_| OnceCell::new()).collect();
        Self { graph, options: *options, pose: pose.copied(), layered, maps: per, robot, base, others }
    }

    /// Whether the planning state of storey `k` is the base one.
    fn is_base(&self, k: Option<u32>) -> bool {
        let Some(k) = k.filter(|_| self.layered) else { return true };
        match self.robot {
            Some(r) => r == k,
            None => self.maps.iter().position(Option::is_some) == Some(k as usize),
        }
    }

    /// The planning state of a storey (`None`: the base), with the warnings a goal there gets.
    pub(crate) fn storey(&self, k: Option<u32>) -> (&Nav, &[String]) {
        if self.is_base(k) {
            return (&self.base, &[]);
        }
        let k = k.unwrap_or(0);
        let Some(cell) = self.others.get(k as usize) else { return (&self.base, &[]) };
        let s = cell.get_or_init(|| self.build(k));
        (&s.nav, &s.warnings)
    }

    /// The planning state of an object's storey.
    pub(crate) fn object_nav(&self, id: ObjectId) -> &Nav {
        self.storey(object_storey(self.graph, id)).0
    }

    /// Path distance from the pose to an object, over the stairs when it is on another storey.
    pub(crate) fn path_distance(
        &self,
        graph: &SceneGraph,
        id: ObjectId,
        options: &QueryOptions,
    ) -> Option<f64> {
        self.object_nav(id).path_distance(graph, id, options)
    }

    /// The planning state of a storey other than the robot's.
    fn build(&self, goal: u32) -> StoreyNav {
        let map = self.maps.get(goal as usize).copied().flatten();
        let mut scratch = Vec::new();
        let mut warnings = Vec::new();
        let (Some(robot), Some(_)) = (self.robot, self.pose) else {
            return StoreyNav { nav: Nav::new(map, None, &self.options, &mut scratch), warnings };
        };
        let lead = format!("the goal is on floor {goal} and the robot on floor {robot}");
        if map.is_none() {
            warnings.push(format!("{lead}; floor {goal} has no map: no target or path there"));
            return StoreyNav { nav: Nav::new(None, None, &self.options, &mut scratch), warnings };
        }
        match self.route(robot, goal) {
            Ok((route, nav)) => {
                let mut nav = nav;
                nav.start_offset_m += route.length_m;
                nav.route = Some(route);
                StoreyNav { nav, warnings }
            }
            Err(why) => {
                warnings.push(format!("{lead}; {why}: no path across floors"));
                StoreyNav { nav: Nav::new(map, None, &self.options, &mut scratch), warnings }
            }
        }
    }

    /// A stair end's storey and point (`top`: its head on the upper storey).
    fn end(&self, s: &Stair, top: bool) -> (u32, Point3<f64>) {
        if top { (s.upper, s.top_in_world) } else { (s.lower, s.bottom_in_world) }
    }

    /// The reachable cell of a planning state nearest a point, within the start search, and the path
    /// distance to the point through it (the last step straight).
    fn reach(&self, nav: &Nav, p: &Point3<f64>) -> Option<(CellIndex, f64)> {
        let (m, pl, r) = (nav.free.as_ref()?, nav.plane.as_ref()?, nav.reached.as_ref()?);
        let k = (self.options.start_search_m / m.resolution_m).ceil() as i64;
        let q = pl.xy(p);
        m.cells_around(m.nearest_cell(p), k)
            .filter_map(|(c, _)| {
                let off = planar(pl.cell_xy(c), q);
                let &(_, d) = r.get(&c)?;
                (off <= self.options.start_search_m).then_some((c, off, d))
            })
            .min_by(|a, b| a.1.total_cmp(&b.1).then(a.2.total_cmp(&b.2)))
            .map(|(c, off, d)| (c, d + off))
    }

    /// The shortest way from the pose to the goal's storey over the stairs, and the planning state
    /// on the goal's storey from where it arrives; or why there is none.
    fn route(&self, robot: u32, goal: u32) -> Result<(Route, Nav), String> {
        let stairs = self.graph.stairs();
        // Storeys joined by stairs at all (maps aside).
        let mut joined = vec![false; self.maps.len()];
        joined[robot as usize] = true;
        let mut grew = true;
        while grew {
            grew = false;
            for s in stairs {
                let (a, b) = (s.lower as usize, s.upper as usize);
                if a < joined.len() && b < joined.len() && joined[a] != joined[b] {
                    (joined[a], joined[b], grew) = (true, true, true);
                }
            }
        }
        if !joined.get(goal as usize).copied().unwrap_or(false) {
            return Err("no known stairs join them".into());
        }
        if self.base.reached.is_none() {
            return Err("the pose has no path on its storey's map".into());
        }
        // Nodes: 2 * stair + top; `walked`: standing at the end having walked there, else arrived by
        // the flight. Dijkstra by linear scans (a building has few stairs).
        let n = 2 * stairs.len();
        let idx = |node: usize, walked: bool| 2 * node + usize::from(walked);
        let mut dist = vec![f64::INFINITY; 2 * n];
        // Predecessor state and, for a walk, the cell it ends at.
        let mut prev: Vec<Option<(usize, Option<CellIndex>)>> = vec![None; 2 * n];
        let mut done = vec![false; 2 * n];
        let mut navs: Vec<Option<Nav>> = (0..n).map(|_| None).collect();
        let mut scratch = Vec::new();
        for (node, s) in (0..n).map(|node| (node, &stairs[node / 2])) {
            let (k, p) = self.end(s, node % 2 == 1);
            if k == robot
                && let Some((c, d)) = self.reach(&self.base, &p)
            {
                let i = idx(node, true);
                dist[i] = self.base.start_offset_m + d;
                prev[i] = Some((usize::MAX, Some(c)));
            }
        }
        let mut arrival = None;
        while let Some(i) = (0..2 * n)
            .filter(|&i| !done[i] && dist[i].is_finite())
            .min_by(|&a, &b| dist[a].total_cmp(&dist[b]))
        {
            done[i] = true;
            let (node, walked) = (i / 2, i % 2 == 1);
            let s = &stairs[node / 2];
            if walked {
                // The flight to the other end.
                let j = idx(node ^ 1, false);
                let d = dist[i] + s.length_m();
                if d < dist[j] {
                    (dist[j], prev[j]) = (d, Some((i, None)));
                }
                continue;
            }
            let (k, p) = self.end(s, node % 2 == 1);
            if k == goal {
                arrival = Some(i);
                break;
            }
            let Some(map) = self.maps.get(k as usize).copied().flatten() else { continue };
            let nav =
                navs[node].get_or_insert_with(|| Nav::new(Some(map), Some(&p), &self.options, &mut scratch));
            for other in (0..n).filter(|&o| o != node) {
                let (ko, po) = self.end(&stairs[other / 2], other % 2 == 1);
                if ko != k {
                    continue;
                }
                if let Some((c, d)) = self.reach(nav, &po) {
                    let j = idx(other, true);
                    let d = dist[i] + nav.start_offset_m + d;
                    if d < dist[j] {
                        (dist[j], prev[j]) = (d, Some((i, Some(c))));
                    }
                }
            }
        }
        let Some(last) = arrival else {
            let missing: Vec<String> = (0..self.maps.len())
                .filter(|&k| joined[k] && self.maps[k].is_none())
                .map(|k| format!("floor {k}"))
                .collect();
            return Err(if missing.is_empty() {
                "the stairs' ends are not reachable on the maps".into()
            } else {
                format!("the stairs' ends are not reachable on the maps ({} has no map)", missing.join(", "))
            });
        };
        let (k, p) = self.end(&stairs[last / 4], (last / 2) % 2 == 1);
        let map = self.maps.get(k as usize).copied().flatten();
        let nav = Nav::new(map, Some(&p), &self.options, &mut scratch);
        if nav.reached.is_none() {
            return Err(format!("the stairs' end on floor {k} is not reachable on its map"));
        }
        // Back along the predecessors: states from the first walk to the arrival.
        let mut chain = vec![last];
        while let Some(&Some((j, _))) = prev.get(*chain.last().unwrap_or(&usize::MAX)) {
            if j == usize::MAX {
                break;
            }
            chain.push(j);
        }
        chain.reverse();
        let mut route = Route { length_m: dist[last], floors: vec![robot], ..Route::default() };
        let point = |p: Point3<f64>| [p.x, p.y, p.z];
        for &i in &chain {
            let (node, walked) = (i / 2, i % 2 == 1);
            let s = &stairs[node / 2];
            let (ko, po) = self.end(s, node % 2 == 1);
            let Some((from, Some(cell))) = prev[i] else {
                // Arrived by a flight: its two ends.
                let (kf, pf) = self.end(s, node % 2 == 0);
                route.stairs.push(StairOnPath {
                    from_floor: kf,
                    to_floor: ko,
                    start: point(pf),
                    end: point(po),
                    length_m: s.length_m(),
                });
                route.points.push(point(po));
                route.floors.push(ko);
                continue;
            };
            debug_assert!(walked);
            let leg =
                if from == usize::MAX { &self.base } else { navs[from / 2].as_ref().unwrap_or(&self.base) };
            route.points.extend(leg.path_to(cell));
            route.points.push(point(po));
        }
        Ok((route, nav))
    }
}

#[cfg(test)]
mod tests;
