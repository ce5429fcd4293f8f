use super::*;

use zing3d_geometry::{Aabb, Traversability, WorldUp};
use zing3d_graph::{GraphConfig, ObjectGeometry, ObjectNode, RoomNode, RoomRegion};

use crate::{GoalKind, QueryResult, answer};

/// Floor 1's height, metres.
const UP: f64 = 2.8;
/// The stair's foot on floor 0 and its head on floor 1.
const FOOT: [f64; 3] = [5.0, 1.0, 0.0];
const HEAD: [f64; 3] = [5.0, 3.0, UP];

/// A box `[x0, y0, x1, y1]` standing on a floor at `z` with a height.
fn rect(r: [f64; 4], z: f64, h: f64) -> Aabb {
    Aabb::new(Point3::new(r[0], r[1], z), Point3::new(r[2], r[3], z + h))
}

/// Two storeys, 6 x 4 m each: a living room on floor 0 (a wall at x = 3 with a gap at y 3-4, a sofa,
/// a plant) and a bedroom right above it (a bed, a lamp), one stair from (5, 1) up to (5, 3).
fn house(stairs: bool) -> SceneGraph {
    let mut g = SceneGraph::new(GraphConfig::default()).expect("graph");
    let outline = |z: f64| {
        let p = |x, y| Point3::new(x, y, z);
        RoomRegion {
            polygon_in_world: vec![p(0.0, 0.0), p(6.0, 0.0), p(6.0, 4.0), p(0.0, 4.0)],
            area_m2: 24.0,
        }
    };
    let mut lounge = RoomNode::new("living room").with_floor(0);
    lounge.region = Some(outline(0.0));
    let mut bedroom = RoomNode::new("bedroom").with_floor(1);
    bedroom.region = Some(outline(UP));
    let (lounge, bedroom) = (g.insert_room(lounge), g.insert_room(bedroom));
    for (label, r, z, h, room) in [
        ("sofa", [0.5, 3.0, 2.0, 3.8], 0.0, 0.8, lounge),
        ("plant", [5.5, 0.2, 5.8, 0.5], 0.0, 1.0, lounge),
        ("bed", [0.5, 2.5, 2.5, 3.5], UP, 0.6, bedroom),
        ("lamp", [2.7, 2.6, 3.0, 2.9], UP, 1.5, bedroom),
    ] {
        let id = g.insert_object(ObjectNode::new(label, ObjectGeometry::from_aabb(rect(r, z, h))));
        g.set_object_room(id, Some(room)).expect("room");
    }
    let floor =
        |index: u32, height_m: f64| FloorNode { index, height_m, ceiling_m: Some(height_m + 2.5), map: None };
    let stair = Stair {
        lower: 0,
        upper: 1,
        bottom_in_world: Point3::from(FOOT),
        top_in_world: Point3::from(HEAD),
        traversals: 2,
    };
    let stairs = if stairs { vec![stair] } else { Vec::new() };
    g.set_floor_layer(vec![floor(0, 0.0), floor(1, UP)], stairs).expect("floors");
    g
}

/// A storey's map: 6 x 4 m of free floor (10 cm cells), its objects' footprints occupied, on floor 0
/// the wall at x = 3 below y = 3.
fn storey_map(g: &SceneGraph, floor_m: f64) -> OccupancyMap {
    let up = WorldUp::z_up();
    let mut cells = std::collections::BTreeMap::new();
    let held: Vec<Aabb> =
        g.objects().map(|(_, o)| *o.bbox()).filter(|b| (b.min.z - floor_m).abs() < 0.1).collect();
    for i in 0..60 {
        for j in 0..40 {
            let (x, y) = ((f64::from(i) + 0.5) * 0.1, (f64::from(j) + 0.5) * 0.1);
            let wall = floor_m == 0.0 && i == 30 && j < 30;
            let object = held.iter().any(|b| x >= b.min.x && x <= b.max.x && y >= b.min.y && y <= b.max.y);
            cells.insert((i, j), !(wall || object));
        }
    }
    let t = Traversability { cell_m: 0.1, floor_m, gravity_from_world: up.gravity_from_world(), cells };
    OccupancyMap::from_traversability(&t, up).expect("map")
}

fn maps(g: &SceneGraph) -> Vec<OccupancyMap> {
    vec![storey_map(g, 0.0), storey_map(g, UP)]
}

/// A camera 1.2 m above floor `k` at `(x, y)`.
fn camera(x: f64, y: f64, k: u32) -> Point3<f64> {
    Point3::new(x, y, f64::from(k) * UP + 1.2)
}

fn ask<'m>(g: &SceneGraph, m: impl Into<FloorMaps<'m>>, q: &str, pose: &Point3<f64>) -> QueryResult {
    answer(g, m, q, Some(pose), &QueryOptions::default()).unwrap_or_else(|e| panic!("{q}: {e}"))
}

fn planar3(a: [f64; 3], b: [f64; 3]) -> f64 {
    (a[0] - b[0]).hypot(a[1] - b[1])
}

/// Where the path passes a point (within 1 mm), if it does.
fn passes(r: &QueryResult, p: [f64; 3]) -> Option<usize> {
    r.path.iter().position(|q| (0..3).all(|k| (q[k] - p[k]).abs() < 1e-3))
}

#[test]
fn a_goal_upstairs_is_reached_over_the_stairs() {
    let g = house(true);
    let m = maps(&g);
    let pose = camera(1.0, 1.0, 0);
    let r = ask(&g, &m[..], "go near the bed", &pose);
    println!("{}", r.summary());
    assert_eq!(r.goal.label, "bed", "{}", r.summary());
    assert_eq!(r.floors_on_path, vec![0, 1], "{}", r.summary());
    let (foot, head) = (passes(&r, FOOT).expect("the foot"), passes(&r, HEAD).expect("the head"));
    assert_eq!(head, foot + 1, "the flight is its two ends");
    // On floor 0 up to the foot, on floor 1 from the head: never through the slab.
    assert!(r.path[..=foot].iter().all(|p| p[2].abs() < 1e-9), "{:?}", r.path);
    assert!(r.path[head..].iter().all(|p| (p[2] - UP).abs() < 1e-9), "{:?}", r.path);
    let first = r.path[0];
    assert!(planar3(first, [pose.x, pose.y, 0.0]) < 0.2, "{first:?}");
    let t = r.target.as_ref().expect("a target");
    assert!((t.position[2] - UP).abs() < 1e-9 && t.distance_to_goal_m <= 1.0, "{t:?}");
    assert_eq!(*r.path.last().expect("a path"), t.position);
    let len = r.path_length_m.expect("a length");
    let flight = Point3::from(HEAD) - Point3::from(FOOT);
    let straight = planar3([pose.x, pose.y, 0.0], FOOT) + flight.norm() + planar3(HEAD, t.position);
    assert!(len >= straight, "{len} < {straight}");
    // Around the wall's end at y = 3 on floor 0: well over the straight legs.
    assert!(len > straight + 1.0 && len < straight + 6.0, "{len} vs {straight}");
    assert_eq!(r.rooms_on_path, vec!["living room".to_string(), "bedroom".to_string()]);
    assert_eq!(r.stairs_on_path.len(), 1);
    let s = &r.stairs_on_path[0];
    assert_eq!((s.from_floor, s.to_floor, s.start, s.end), (0, 1, FOOT, HEAD));
    // The lamp upstairs is kept with its distance over the stairs; nothing of floor 0 is near the bed.
    let lamp = r.kept.iter().find(|k| k.label == "lamp").expect("the lamp");
    assert!(lamp.path_distance_m.is_some_and(|d| d > straight - planar3(HEAD, t.position)), "{lamp:?}");
    assert!(r.kept.iter().all(|k| k.label != "sofa"), "{:?}", r.kept);
    assert!(r.warnings.is_empty(), "{:?}", r.warnings);
}

#[test]
fn on_the_robot_s_storey_the_answer_is_the_single_map_answer() {
    let g = house(true);
    let m = maps(&g);
    let pose = camera(1.0, 1.0, 0);
    let both = ask(&g, &m[..], "go near the sofa", &pose);
    let one = ask(&g, Some(&m[0]), "go near the sofa", &pose);
    assert_eq!(both, one);
    assert!(both.floors_on_path.is_empty() && both.stairs_on_path.is_empty(), "{}", both.summary());
    assert!(both.path_length_m.is_some() && both.path.iter().all(|p| p[2] == 0.0));
    assert_eq!(both.rooms_on_path, vec!["living room".to_string()]);
    // The maps in any order.
    let reversed = vec![&m[1], &m[0]];
    assert_eq!(ask(&g, reversed, "go near the sofa", &pose), one);
}

#[test]
fn without_stairs_the_goal_upstairs_has_a_target_and_no_path() {
    let g = house(false);
    let m = maps(&g);
    let r = ask(&g, &m[..], "go near the bed", &camera(1.0, 1.0, 0));
    println!("{}", r.summary());
    assert_eq!(r.goal.label, "bed");
    assert!(r.path.is_empty() && r.path_length_m.is_none() && r.floors_on_path.is_empty(), "{}", r.summary());
    let t = r.target.as_ref().expect("a target on floor 1");
    assert!((t.position[2] - UP).abs() < 1e-9, "{t:?}");
    assert!(
        r.warnings.iter().any(|w| w
            == "the goal is on floor 1 and the robot on floor 0; no known stairs join them: no path across floors"),
        "{:?}",
        r.warnings
    );
    // Stairs, but no map of floor 1: the goal, no target, no path.
    let g = house(true);
    let r = ask(&g, Some(&m[0]), "go near the bed", &camera(1.0, 1.0, 0));
    assert!(r.target.is_none() && r.path.is_empty(), "{}", r.summary());
    assert!(r.warnings.iter().any(|w| w.contains("floor 1 has no map")), "{:?}", r.warnings);
    // A map of no storey is ignored, with a warning.
    let mut stray = m[1].clone();
    stray.floor_m = 1.4;
    let r = ask(&g, vec![&m[0], &stray], "go near the sofa", &camera(1.0, 1.0, 0));
    assert!(r.warnings.iter().any(|w| w.contains("matches no storey")), "{:?}", r.warnings);
    assert!(r.path_length_m.is_some(), "{}", r.summary());
}

#[test]
fn a_room_upstairs_is_a_goal_over_the_stairs() {
    let g = house(true);
    let m = maps(&g);
    let r = ask(&g, &m[..], "go to the bedroom", &camera(1.0, 1.0, 0));
    println!("{}", r.summary());
    assert_eq!((r.goal.kind, r.goal.label.as_str()), (GoalKind::Room, "bedroom"));
    assert_eq!(r.floors_on_path, vec![0, 1], "{}", r.summary());
    let t = r.target.as_ref().expect("a target");
    assert!((t.position[2] - UP).abs() < 1e-9, "{t:?}");
    assert!(passes(&r, FOOT).is_some() && passes(&r, HEAD).is_some(), "{:?}", r.path);
    assert_eq!(r.rooms_on_path, vec!["living room".to_string(), "bedroom".to_string()]);
    // The bedroom's objects are kept, not the living room's.
    assert!(
        r.kept.iter().any(|k| k.label == "lamp") && r.kept.iter().all(|k| k.label != "sofa"),
        "{:?}",
        r.kept
    );
}

#[test]
fn going_down_takes_the_stairs_head_first() {
    let g = house(true);
    let m = maps(&g);
    let r = ask(&g, &m[..], "go near the plant", &camera(1.0, 1.0, 1));
    println!("{}", r.summary());
    assert_eq!(r.goal.label, "plant");
    assert_eq!(r.floors_on_path, vec![1, 0], "{}", r.summary());
    let (foot, head) = (passes(&r, FOOT).expect("the foot"), passes(&r, HEAD).expect("the head"));
    assert_eq!(foot, head + 1);
    assert!((r.path[0][2] - UP).abs() < 1e-9 && r.path.last().is_some_and(|p| p[2] == 0.0));
    let s = &r.stairs_on_path[0];
    assert_eq!((s.from_floor, s.to_floor, s.start, s.end), (1, 0, HEAD, FOOT));
}

#[test]
fn a_single_map_without_a_floor_layer_never_changes_storey() {
    let mut g = house(true);
    let m = storey_map(&g, 0.0);
    g.set_floor_layer(Vec::new(), Vec::new()).expect("no floors");
    let r = ask(&g, Some(&m), "go near the sofa", &camera(1.0, 1.0, 0));
    assert!(r.path_length_m.is_some(), "{}", r.summary());
    assert!(r.floors_on_path.is_empty() && r.stairs_on_path.is_empty());
    // Several maps without a floor layer: the first, with a warning.
    let two = [m.clone(), storey_map(&house(true), UP)];
    let r2 = ask(&g, &two[..], "go near the sofa", &camera(1.0, 1.0, 0));
    assert_eq!((r2.path.clone(), r2.path_length_m), (r.path.clone(), r.path_length_m));
    assert!(r2.warnings.iter().any(|w| w.contains("no floor layer")), "{:?}", r2.warnings);
}
