//! A room as the goal ("go to the kitchen"): the room of the type named (the nearest by path when
//! several are), and a navigation target inside it on its doorway side.
//!
//! The target is a free cell of the inflated map inside the room's region (its extent's footprint
//! without one: then a cell no other room's extent holds, its depth measured to the edge of that
//! part, since extents overlap), at least [`ROOM_INSIDE_M`] inside the area's boundary (half the
//! deepest cell's depth in a room too narrow for that): with a pose, the one with the shortest path,
//! which is just inside the doorway the path comes through; without, the one nearest the room's
//! middle.

use zing3d_geometry::nalgebra::{Point3, Vector3};
use zing3d_graph::{ObjectId, RoomId};

use crate::constraint::Scene;
use crate::floors::Planner;
use crate::map::CellIndex;
use crate::nav::Nav;
use crate::parse::{ParsedQuery, RoomRef};
use crate::region::{self, Area};
use crate::{
    Cell, Goal, GoalKind, QueryError, QueryOptions, QueryResult, Result, Target, keep, relations_among,
};

/// A room's target is at least this far inside its area's boundary, metres: past the doorway, not in it.
pub const ROOM_INSIDE_M: f64 = 0.5;

/// A cell a room's target may be: its depth inside the area, whether no other room's area holds
/// it, and its path distance (with a pose).
struct Candidate {
    cell: CellIndex,
    depth_m: f64,
    exclusive: bool,
    path_m: Option<f64>,
    to_centre_m: f64,
}

/// The answer to a query whose goal is a room.
pub(crate) fn answer_room(
    scene: &Scene<'_>,
    planner: &Planner<'_>,
    parsed: &ParsedQuery,
    room: &RoomRef,
    query: &str,
    options: &QueryOptions,
    mut warnings: Vec<String>,
) -> Result<QueryResult> {
    let graph = scene.graph;
    let rooms: Vec<RoomId> =
        graph.rooms().filter(|(_, r)| room.matches(&r.room_type, r.instance)).map(|(id, _)| id).collect();
    if rooms.is_empty() {
        let known: Vec<String> = graph.rooms().map(|(_, r)| r.name()).collect();
        return Err(QueryError::NoRoom { room: room.name(), known });
    }
    if !parsed.constraints.is_empty() {
        let c: Vec<String> = parsed.constraints.iter().map(|c| c.phrase()).collect();
        warnings.push(format!("a room is the goal: {:?} is not applied to it", c.join(" and ")));
    }
    // Each room with its best cell (on its storey, over the stairs from another); the nearest by
    // path with a pose, else the first with a cell.
    let mut best: Option<(RoomId, Option<Candidate>, &Nav, &[String])> = None;
    // The path before the room's storey's start cell, metres (0 on the pose's storey).
    let before = |nav: &Nav| if nav.route.is_some() { nav.start_offset_m } else { 0.0 };
    for &id in &rooms {
        let (nav, notes) = planner.storey(crate::floors::room_storey(graph, id));
        let cell = scene.areas.area(id).and_then(|a| target_cell(scene, nav, id, a));
        let better = match (&best, &cell) {
            (None, _) => true,
            (Some((_, None, _, _)), Some(_)) => true,
            (Some((_, Some(b), bn, _)), Some(c)) => {
                c.path_m.map_or(0.0, |d| d + before(nav)) < b.path_m.map_or(0.0, |d| d + before(bn))
            }
            _ => false,
        };
        if better {
            best = Some((id, cell, nav, notes));
        }
    }
    let Some((id, cell, nav, notes)) = best else {
        return Err(QueryError::NoRoom { room: room.name(), known: Vec::new() });
    };
    warnings.extend(notes.iter().cloned());
    let node = graph.room(id).ok_or_else(|| QueryError::NoRoom { room: room.name(), known: Vec::new() })?;
    let name = node.name();
    let area = scene.areas.area(id);
    let centre = room_centre(scene, id, area);
    let mut why = vec![format!("the {} named", name)];
    if rooms.len() > 1 {
        why.push(format!(
            "{} of {} rooms of the type",
            if nav.reached.is_some() { "the nearest by path" } else { "the first" },
            rooms.len()
        ));
    }
    let goal = Goal {
        kind: GoalKind::Room,
        id: id.0,
        label: name.clone(),
        room: Some(name.clone()),
        centroid: [centre.x, centre.y, centre.z],
        score: 1.0,
        why,
    };

    let (mut target, mut path, mut path_length_m, mut rooms_on_path) = (None, Vec::new(), None, Vec::new());
    match (&nav.free, &nav.plane, &cell) {
        (Some(m), Some(pl), Some(c)) => {
            let p = m.centre_of(c.cell);
            let (a, b) = (pl.cell_xy(c.cell), pl.xy(&centre));
            let yaw = if (b[0] - a[0]).hypot(b[1] - a[1]) > 1e-6 {
                (b[1] - a[1]).atan2(b[0] - a[0]).to_degrees()
            } else {
                0.0
            };
            target = Some(Target { position: [p.x, p.y, p.z], yaw_deg: yaw, distance_to_goal_m: 0.0 });
            if let Some(d) = c.path_m {
                path_length_m = Some(d + nav.start_offset_m);
                path = nav.path_to(c.cell);
                rooms_on_path = region::rooms_on_path(&scene.areas, graph, &path, m.resolution_m);
            }
            if !c.exclusive {
                warnings.push(format!(
                    "the {name} is known only by its extent, which other rooms' extents cover; the target may \
                     lie in one of them"
                ));
            }
        }
        (Some(_), _, None) if area.is_none() => {
            warnings.push(format!("the {name} has neither a region nor an extent: no target inside it"));
        }
        (Some(_), _, None) => warnings.push(format!(
            "no free cell inside the {name}{}",
            if nav.reached.is_some() { " is reachable from the pose" } else { "" }
        )),
        _ => warnings.push(crate::NO_MAP.into()),
    }

    // The pruned set: the room's objects, nearest the target (or the room's middle) first.
    let from = target.as_ref().map_or(centre, |t| Point3::from(t.position));
    let candidates: Vec<(f64, ObjectId, String)> = graph
        .objects()
        .filter(|(oid, _)| scene.areas.object_room(graph, *oid) == Some(id))
        .map(|(oid, o)| {
            let d = o.bbox().distance_to_point(&from);
            (-d, oid, format!("in the {name}, {d:.2} m from the target"))
        })
        .collect();
    let kept = keep(graph, planner, candidates, options);
    let (floors_on_path, stairs_on_path) =
        if path.is_empty() { Default::default() } else { nav.floors_on_path() };
    // Relations among the kept objects only (the goal is no object).
    let relations = match kept.first() {
        Some(k) => relations_among(graph, k.id, &kept),
        None => Vec::new(),
    };
    Ok(QueryResult {
        query: query.to_string(),
        ranker: "offline".into(),
        goal,
        target,
        path_length_m,
        path,
        rooms_on_path,
        floors_on_path,
        stairs_on_path,
        kept,
        relations,
        constraints: Vec::new(),
        prompt_tokens: 0,
        vlm: None,
        warnings,
    })
}

/// The room's target cell (see the module docs), if any free cell lies inside its area.
fn target_cell(scene: &Scene<'_>, nav: &Nav, id: RoomId, area: &Area) -> Option<Candidate> {
    let m = nav.free.as_ref()?;
    let world_from_map = m.world_from_map();
    let centre = area.centre();
    let mut all = Vec::new();
    for j in 0..m.height {
        for i in 0..m.width {
            let cell = (i, j);
            if m.get(cell) != Cell::Free {
                continue;
            }
            let q = scene.areas.xy(&(world_from_map * m.centre_in_map(cell)));
            if !area.contains(q) {
                continue;
            }
            let path_m = match &nav.reached {
                Some(r) => match r.get(&cell) {
                    Some(&(_, d)) => Some(d),
                    None => continue,
                },
                None => None,
            };
            // An extent's depth is to the boundary of the part no other extent covers.
            let (mut depth_m, mut exclusive) = (area.depth(q), true);
            if !area.is_region() {
                for (_, a) in scene
                    .areas
                    .rooms
                    .iter()
                    .filter(|(o, a)| *o != id && !a.is_region() && scene.areas.same_storey(*o, id))
                {
                    let d = a.depth(q);
                    exclusive &= d < 0.0;
                    depth_m = depth_m.min(-d);
                }
            }
            let to_centre_m = (q[0] - centre[0]).hypot(q[1] - centre[1]);
            all.push(Candidate { cell, depth_m, exclusive, path_m, to_centre_m });
        }
    }
    if all.iter().any(|c| c.exclusive) {
        all.retain(|c| c.exclusive);
    }
    let deepest = all.iter().map(|c| c.depth_m).fold(0.0, f64::max);
    let floor = ROOM_INSIDE_M.min(0.5 * deepest);
    all.into_iter().filter(|c| c.depth_m >= floor).min_by(|a, b| match (a.path_m, b.path_m) {
        (Some(x), Some(y)) => x.total_cmp(&y).then(b.depth_m.total_cmp(&a.depth_m)),
        _ => a.to_centre_m.total_cmp(&b.to_centre_m),
    })
}

/// A room's middle in the world: its area's centre at floor height (the region's outline, or the
/// extent's bottom), else the mean of its objects' centroids.
fn room_centre(scene: &Scene<'_>, id: RoomId, area: Option<&Area>) -> Point3<f64> {
    let graph = scene.graph;
    let gravity_from_world = graph.config().world_up.gravity_from_world();
    let node = graph.room(id);
    let height = node.and_then(|r| {
        let heights: Vec<f64> = match (&r.region, &r.extent) {
            (Some(region), _) if !region.polygon_in_world.is_empty() => {
                region.polygon_in_world.iter().map(|p| (gravity_from_world * p.coords).z).collect()
            }
            (_, Some(e)) => e.corners().iter().map(|p| (gravity_from_world * p.coords).z).collect(),
            _ => Vec::new(),
        };
        let low = heights.iter().copied().fold(f64::INFINITY, f64::min);
        let mean = heights.iter().sum::<f64>() / heights.len().max(1) as f64;
        (!heights.is_empty()).then(|| if r.region.is_some() { mean } else { low })
    });
    match (area, height) {
        (Some(a), Some(h)) => {
            let c = a.centre();
            Point3::from(gravity_from_world.inverse() * Vector3::new(c[0], c[1], h))
        }
        _ => {
            let pts: Vec<Point3<f64>> =
                graph.room_objects(id).filter_map(|o| graph.object(o)).map(|o| o.centroid()).collect();
            let n = pts.len().max(1) as f64;
            Point3::from(pts.iter().fold(Vector3::zeros(), |s, p| s + p.coords) / n)
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{OccupancyMap, answer};
    use zing3d_geometry::Aabb;
    use zing3d_graph::{GraphConfig, ObjectGeometry, ObjectNode, RoomNode, RoomRegion, SceneGraph};

    /// Two rooms side by side, 4 x 3 m each (10 cm cells), a wall at x = 4 with a 1 m door at y 1-2;
    /// the kitchen on the right. Rooms with regions, or with extents overlapping by 0.6 m (the engine's
    /// inflated boxes), and a bedroom box that reaches into the living room's corner where the path starts.
    fn house(regions: bool) -> (SceneGraph, OccupancyMap) {
        let map = crate::map::walled_map(80, 30, |i, j| i == 40 && !(10..20).contains(&j));
        let mut g = SceneGraph::new(GraphConfig::default()).expect("graph");
        let rect = |x0: f64, x1: f64| {
            vec![
                Point3::new(x0, 0.0, 0.0),
                Point3::new(x1, 0.0, 0.0),
                Point3::new(x1, 3.0, 0.0),
                Point3::new(x0, 3.0, 0.0),
            ]
        };
        let mut lounge = RoomNode::new("living room");
        let mut kitchen = RoomNode::new("kitchen");
        if regions {
            lounge.region = Some(RoomRegion { polygon_in_world: rect(0.0, 4.0), area_m2: 12.0 });
            kitchen.region = Some(RoomRegion { polygon_in_world: rect(4.0, 8.0), area_m2: 12.0 });
        } else {
            lounge.extent = Some(Aabb::new(Point3::new(-0.3, -0.3, 0.0), Point3::new(4.3, 3.3, 2.5)));
            kitchen.extent = Some(Aabb::new(Point3::new(3.7, -0.3, 0.0), Point3::new(8.3, 3.3, 2.5)));
        }
        let lounge = g.insert_room(lounge);
        let kitchen = g.insert_room(kitchen);
        // A bedroom whose inflated box reaches 0.5 m into the living room's lower left corner.
        let bedroom = g.insert_room(
            RoomNode::new("bedroom")
                .with_extent(Aabb::new(Point3::new(-3.0, -3.0, 0.0), Point3::new(0.5, 0.5, 2.5))),
        );
        let _ = bedroom;
        for (label, x, room) in [("sofa", 1.0, lounge), ("counter", 7.0, kitchen), ("fridge", 7.5, kitchen)] {
            let b = Aabb::new(Point3::new(x, 2.5, 0.0), Point3::new(x + 0.4, 2.9, 1.0));
            let id = g.insert_object(ObjectNode::new(label, ObjectGeometry::from_aabb(b)));
            g.set_object_room(id, Some(room)).expect("room");
        }
        (g, map)
    }

    #[test]
    fn go_to_the_kitchen_gives_a_target_inside_it_just_past_the_door() {
        // Issue 25: "go to the kitchen" returned the kitchen counter.
        for regions in [true, false] {
            let (g, map) = house(regions);
            let pose = Point3::new(0.3, 0.3, 0.0);
            let r = answer(&g, Some(&map), "go to the kitchen", Some(&pose), &QueryOptions::default())
                .expect("answer");
            assert_eq!((r.goal.kind, r.goal.label.as_str()), (GoalKind::Room, "kitchen"), "{}", r.summary());
            let t = r.target.as_ref().expect("a target");
            // Inside the kitchen (x > 4), a little past the door (x = 4, y 1-2), not at the counter.
            assert!(t.position[0] > 4.0 + ROOM_INSIDE_M - 0.05 && t.position[0] < 5.2, "{t:?}");
            assert!(t.position[1] > 0.8 && t.position[1] < 2.2, "{t:?}");
            assert!(r.kept.iter().any(|k| k.label == "counter"), "{:?}", r.kept);
            // The path grazes the bedroom's box at its start and never enters it.
            assert_eq!(r.rooms_on_path, vec!["living room".to_string(), "kitchen".to_string()], "{regions}");
            // Without a pose: near the room's middle.
            let r = answer(&g, Some(&map), "take me to the kitchen", None, &QueryOptions::default())
                .expect("answer");
            let t = r.target.expect("a target");
            assert!((t.position[0] - 6.0).abs() < 0.3 && (t.position[1] - 1.5).abs() < 0.3, "{t:?}");
        }
    }

    #[test]
    fn where_can_i_sit_takes_the_nearest_seat_from_the_pose() {
        let (mut g, map) = house(true);
        let b = Aabb::new(Point3::new(7.0, 0.4, 0.0), Point3::new(7.6, 1.0, 0.9));
        let chair = g.insert_object(ObjectNode::new("armchair", ObjectGeometry::from_aabb(b)));
        let o = QueryOptions::default();
        let from_kitchen = Point3::new(7.5, 2.0, 0.0);
        let r = answer(&g, Some(&map), "where can I sit?", Some(&from_kitchen), &o).expect("answer");
        assert_eq!(r.goal.id, chair.0, "{}", r.summary());
        let from_lounge = Point3::new(0.5, 2.0, 0.0);
        let r = answer(&g, Some(&map), "where can I sit?", Some(&from_lounge), &o).expect("answer");
        assert_eq!(r.goal.label, "sofa", "{}", r.summary());
    }

    #[test]
    fn a_room_the_graph_lacks_is_an_error_naming_the_rooms_it_has() {
        let (g, map) = house(true);
        let e = answer(&g, Some(&map), "go to the garage", None, &QueryOptions::default())
            .expect_err("no garage");
        let text = e.to_string();
        assert!(text.contains("garage") && text.contains("kitchen"), "{text}");
    }
}
