//! Tests of the room, doorway and storey scores.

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
    t.doorways = vec![TruthDoorway { position: [4.0, 2.0, 0.0], width_m: 0.9, rooms: [1, 2], open: false }];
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
    g.set_room_edge(a, c, 0, Some(Doorway { position_in_world: Point3::new(4.0, 2.0, 0.0), width_m: 0.9 }))
        .expect("rooms exist");
    let r = eval(&g, &truth);
    assert_eq!(r.room_details.iter().map(|d| d.room).collect::<Vec<_>>(), vec![Some(a), Some(b)]);
    assert_eq!((r.doorways_matched, r.doorway_rooms_correct), (1, Some(0.0)), "joins a and c, not a and b");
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

#[test]
fn an_open_plan_space_scores_as_one_room_or_as_its_rooms_whichever_the_graph_mapped() {
    // The kitchen and the bedroom of `two_rooms` open to each other (the opening at x = 4).
    let mut truth = two_rooms();
    truth.doorways[0].open = true;
    truth.doorways[0].width_m = 3.4;
    let mut g = empty_graph();
    let ids: Vec<_> = truth
        .objects
        .iter()
        .map(|t| g.insert_object(node_from(&t.label, box_cloud(t.obb.centre, t.obb.half_extents))))
        .collect();
    // Mapped as one room over both, typed as the bedroom: one space, IoU 1, typed right, every
    // object in it, the opening no doorway to find.
    let whole = g.insert_room(room_with("bedroom", &rect(0.0, 0.0, 8.0, 4.0)));
    for &id in &ids {
        g.set_object_room(id, Some(whole)).expect("exists");
    }
    let r = eval(&g, &truth);
    assert_eq!(r.open_plan_joined, Some(true), "{r}");
    assert_eq!((r.room_count, r.truth_room_count, r.rooms_matched), (1, 1, 1), "{r}");
    assert!((r.room_iou_median.expect("defined") - 1.0).abs() < 1e-9, "{r:?}");
    assert_eq!((r.room_type_precision, r.object_in_room_accuracy), (Some(1.0), Some(1.0)));
    assert_eq!((r.truth_doorway_count, r.doorway_recall), (0, None));
    assert_eq!(r.room_details[0].joined, vec![2]);
    assert!(r.to_string().contains("open-plan spaces scored as one room each"), "{r}");
    // The same graph against the truth with a door there: two rooms, one matched at IoU 0.5.
    let r_door = eval(&g, &two_rooms());
    assert_eq!((r_door.open_plan_joined, r_door.truth_room_count, r_door.rooms_matched), (None, 2, 1));
    assert!((r_door.room_iou_median.expect("defined") - 0.25).abs() < 1e-9, "{r_door:?}");

    // Mapped as its two rooms with a passage between them: scored as two rooms, the opening a
    // doorway found.
    let mut g2 = empty_graph();
    let a = g2.insert_room(room_with("kitchen", &rect(0.0, 0.0, 4.0, 4.0)));
    let b = g2.insert_room(room_with("bedroom", &rect(4.0, 0.0, 8.0, 4.0)));
    g2.set_room_edge(a, b, 0, Some(Doorway { position_in_world: Point3::new(4.0, 2.0, 0.0), width_m: 3.4 }))
        .expect("rooms exist");
    let r = eval(&g2, &truth);
    assert_eq!(r.open_plan_joined, Some(false), "{r}");
    assert_eq!((r.truth_room_count, r.rooms_matched, r.room_iou_median), (2, 2, Some(1.0)));
    assert_eq!((r.truth_doorway_count, r.doorway_recall, r.doorway_rooms_correct), (1, Some(1.0), Some(1.0)));
    assert!(r.room_details.iter().all(|d| d.joined.is_empty()));
}

#[test]
fn the_union_of_polygons_counts_their_overlap_once() {
    let (a, b) = (rect(0.0, 0.0, 2.0, 2.0), rect(1.0, 0.0, 3.0, 2.0));
    // The union of two overlapping squares (area 6) against the rectangle over both: 6 / 6.
    let both = rect(0.0, 0.0, 3.0, 2.0);
    assert!((union_iou(&[&a, &b], &[&both]) - 1.0).abs() < 1e-9);
    // Against one of them: 4 / 6.
    assert!((union_iou(&[&a, &b], &[&a]) - 4.0 / 6.0).abs() < 1e-9);
    assert_eq!(union_iou(&[&a], &[&a]), polygon_iou(&a, &a));
    assert_eq!(union_iou(&[], &[&a]), 0.0);
}
