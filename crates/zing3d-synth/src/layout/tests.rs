//! Tests of the room layout and furnishing.

use zing3d_eval::{SceneTruth, TruthObject};

use super::*;
use crate::truth::{Seen, scene_truth};

/// The truth of the default scene of `seed` (4 rooms), nothing seen.
fn truth(seed: u64) -> (Scene, SceneTruth) {
    let s = generate(&LayoutConfig { seed, rooms: 4, ..LayoutConfig::default() });
    let t = scene_truth(&s, &Seen::default());
    (s, t)
}

/// Gap between two axis-aligned boxes, metres (0 when they touch or overlap).
fn gap(a: &TruthObject, b: &TruthObject) -> f64 {
    (0..3)
        .map(|i| (a.aabb_min[i] - b.aabb_max[i]).max(b.aabb_min[i] - a.aabb_max[i]).max(0.0).powi(2))
        .sum::<f64>()
        .sqrt()
}

fn same_model(a: &TruthObject, b: &TruthObject) -> bool {
    a.label == b.label
        && a.room == b.room
        && (0..3).all(|i| (a.obb.half_extents[i] - b.obb.half_extents[i]).abs() < 1e-9)
}

/// Pairs of distinct objects of one model in one room whose boxes are within `within_m`.
fn twins<'a>(t: &'a SceneTruth, label: &str, within_m: f64) -> Vec<(&'a TruthObject, &'a TruthObject)> {
    let of: Vec<&TruthObject> = t.objects.iter().filter(|o| label.is_empty() || o.label == label).collect();
    let mut out = Vec::new();
    for (i, a) in of.iter().enumerate() {
        for b in &of[i + 1..] {
            if same_model(a, b) && gap(a, b) <= within_m {
                out.push((*a, *b));
            }
        }
    }
    out
}

#[test]
fn default_scenes_hold_identical_objects_side_by_side_and_chairs_around_a_table() {
    for seed in 1..=5 {
        let (s, t) = truth(seed);
        // Same ballpark as before the twins: 4 rooms, 30-45 objects.
        assert_eq!(s.rooms.len(), 4);
        assert!((30..=45).contains(&s.objects.len()), "seed {seed}: {} objects", s.objects.len());
        // At least one pair of one model side by side, in its own truth objects, "next to" each other.
        let pairs = twins(&t, "", 0.5);
        let furniture: Vec<_> =
            pairs.iter().filter(|(a, _)| a.category == "furniture" || a.category == "electronics").collect();
        assert!(!furniture.is_empty(), "seed {seed}: no identical furniture side by side");
        for (a, b) in &furniture {
            assert_ne!(a.id, b.id);
            if gap(a, b) <= crate::truth::NEXT_TO_M && a.resting_on == b.resting_on {
                assert!(
                    t.relations.iter().any(|r| r.predicate == "next to"
                        && ((r.subject, r.object) == (a.id, b.id) || (r.subject, r.object) == (b.id, a.id))),
                    "seed {seed}: twins {} and {} not next to each other",
                    a.id,
                    b.id
                );
            }
        }
        // A table with at least two identical chairs around it.
        let around = t
            .objects
            .iter()
            .filter(|o| o.label == "dining table" || o.label == "kitchen table")
            .map(|table| {
                let chairs: Vec<_> = t
                    .objects
                    .iter()
                    .filter(|c| c.label == "dining chair" && c.room == table.room && gap(c, table) < 0.3)
                    .collect();
                assert!(chairs.iter().all(|c| same_model(c, chairs[0]) && c.colour == chairs[0].colour));
                chairs.len()
            })
            .max()
            .unwrap_or(0);
        assert!(around >= 2, "seed {seed}: no table with chairs around it");
    }
}

#[test]
fn bedrooms_hold_twin_beds_or_a_double_bed_between_twin_nightstands() {
    let (mut twin_rooms, mut double_rooms) = (Vec::new(), 0);
    for (seed, rooms) in (1..=5).map(|s| (s, 4)).chain((1..=6).map(|s| (s, 8))) {
        let s = generate(&LayoutConfig { seed, rooms, ..LayoutConfig::default() });
        let t = scene_truth(&s, &Seen::default());
        for room in s.rooms.iter().filter(|r| r.room_type == RoomType::Bedroom) {
            let id = room.index as u32 + 1;
            let beds: Vec<_> = t.objects.iter().filter(|o| o.room == id && o.label == "bed").collect();
            let stands: Vec<_> =
                t.objects.iter().filter(|o| o.room == id && o.label == "nightstand").collect();
            assert!(stands.iter().all(|n| same_model(n, stands[0]) && n.colour == stands[0].colour));
            if beds.len() == 2 {
                assert!(same_model(beds[0], beds[1]) && beds[0].colour == beds[1].colour);
                // Side by side against one wall, a nightstand between them.
                assert!((beds[0].obb.yaw_rad - beds[1].obb.yaw_rad).abs() < 1e-9);
                assert!(
                    gap(beds[0], beds[1]) < 0.7,
                    "seed {seed}: beds {:.2} m apart",
                    gap(beds[0], beds[1])
                );
                assert_eq!(stands.len(), 2, "seed {seed}");
                twin_rooms.push((seed, rooms));
            } else {
                assert!(beds.len() <= 1, "seed {seed}: {} beds", beds.len());
                double_rooms += usize::from(beds.len() == 1 && stands.len() == 2);
            }
        }
    }
    // The first bedroom is a twin room where the row fits: among the default scenes only seed 1 has a
    // bedroom, and it is one.
    println!("twin rooms (seed, rooms): {twin_rooms:?}; {double_rooms} double bedrooms");
    assert!(twin_rooms.contains(&(1, 4)), "{twin_rooms:?}");
    assert!(twin_rooms.len() >= 3, "{twin_rooms:?}");
    assert!(double_rooms >= 2, "{double_rooms} double bedrooms with two nightstands");
}

#[test]
fn twin_monitors_stand_side_by_side_on_the_desk() {
    let mut seen = 0;
    for seed in 1..=12 {
        let s = generate(&LayoutConfig { seed, rooms: 6, ..LayoutConfig::default() });
        let t = scene_truth(&s, &Seen::default());
        for (a, b) in twins(&t, "computer monitor", 0.1) {
            let desk = a.resting_on.expect("a monitor stands on the desk");
            assert_eq!(b.resting_on, Some(desk));
            assert!(
                t.relations
                    .iter()
                    .any(|r| r.subject == a.id && r.object == desk && r.predicate == "on top of")
            );
            assert!((a.obb.yaw_rad - b.obb.yaw_rad).abs() < 1e-9);
            seen += 1;
        }
    }
    println!("{seen} desks with twin monitors");
    assert!(seen >= 3, "{seen} desks with twin monitors");
}

#[test]
fn thin_furniture_appears_and_wall_shelves_hang_over_free_floor() {
    let (mut side_tables, mut shelves) = (0, 0);
    for seed in 1..=10 {
        let s = generate(&LayoutConfig { seed, rooms: 5, ..LayoutConfig::default() });
        let t = scene_truth(&s, &Seen::default());
        side_tables += t.objects.iter().filter(|o| o.label == "side table").count();
        for shelf in t.objects.iter().filter(|o| o.label == "wall shelf") {
            shelves += 1;
            assert!(shelf.aabb_min[2] > 1.0);
            // Nothing standing on the floor reaches under it.
            for o in t
                .objects
                .iter()
                .filter(|o| o.room == shelf.room && o.resting_on.is_none() && o.id != shelf.id)
            {
                let overlap_xy =
                    (0..2).all(|i| o.aabb_min[i] < shelf.aabb_max[i] && shelf.aabb_min[i] < o.aabb_max[i]);
                assert!(
                    !overlap_xy || o.aabb_max[2] < shelf.aabb_min[2] - 0.1 || o.label == "wall shelf",
                    "seed {seed}: {} under the shelf",
                    o.label
                );
            }
        }
    }
    println!("{side_tables} side tables, {shelves} wall shelves");
    assert!(side_tables >= 2 && shelves >= 2, "{side_tables} side tables, {shelves} wall shelves");
}

/// Whether a point lies inside the house's structure (walls, floors, ceilings: axis-aligned boxes).
fn structure_at(s: &Scene, p: &Point3<f64>) -> bool {
    s.cuboids
        .iter()
        .filter(|c| c.instance == 0)
        .any(|c| (0..3).all(|i| (p[i] - c.centre[i]).abs() <= c.half[i]))
}

#[test]
fn door_widths_are_drawn_in_the_range_asked_and_leave_the_rooms_and_doors_in_place() {
    for seed in 1..=5 {
        let plain = generate(&LayoutConfig { seed, rooms: 5, ..LayoutConfig::default() });
        let varied =
            generate(&LayoutConfig { seed, rooms: 5, door_width_m: [0.8, 1.0], ..LayoutConfig::default() });
        assert!(plain.doors.iter().all(|d| d.width_m == DOOR_WIDTH_M && !d.open));
        assert_eq!(plain.rooms, varied.rooms, "seed {seed}: the rooms do not move with the widths");
        assert_eq!(plain.doors.len(), varied.doors.len());
        for (a, b) in plain.doors.iter().zip(&varied.doors) {
            assert_eq!(a.rooms, b.rooms);
            assert!((a.centre - b.centre).norm() < 1e-9, "seed {seed}: a door moved: {a:?} -> {b:?}");
            assert!((0.8..=1.0).contains(&b.width_m), "seed {seed}: {b:?}");
        }
        let widths: Vec<f64> = varied.doors.iter().map(|d| d.width_m).collect();
        assert!(widths.windows(2).any(|w| (w[0] - w[1]).abs() > 1e-3), "seed {seed}: widths {widths:?}");
        // The wall leaves exactly the door's width open at floor level, at its centre.
        for d in &varied.doors {
            let half = d.width_m / 2.0;
            let blocked = |u: f64| {
                let p = if d.crossed_along_x {
                    Point3::new(d.centre.x, d.centre.y + u, 1.0)
                } else {
                    Point3::new(d.centre.x + u, d.centre.y, 1.0)
                };
                structure_at(&varied, &p)
            };
            assert!(!blocked(0.0) && !blocked(half - 0.02) && !blocked(-(half - 0.02)), "seed {seed}: {d:?}");
            assert!(blocked(half + 0.03) && blocked(-(half + 0.03)), "seed {seed}: {d:?} is wider");
        }
    }
}

#[test]
fn an_open_plan_joins_a_living_room_to_its_kitchen_with_the_wall_gone_but_for_stubs() {
    let mut living_kitchen = 0;
    for seed in 1..=8 {
        for floors in [1, 2] {
            let s = generate(&LayoutConfig {
                seed,
                rooms: 4,
                floors,
                open_plan: true,
                ..LayoutConfig::default()
            });
            let open: Vec<&Door> = s.doors.iter().filter(|d| d.open).collect();
            assert_eq!(open.len(), floors, "seed {seed}: one open plan per storey: {open:?}");
            for d in open {
                let (a, b) = (&s.rooms[d.rooms.0], &s.rooms[d.rooms.1]);
                assert_eq!(a.floor, b.floor);
                let types = [a.room_type, b.room_type];
                living_kitchen +=
                    usize::from(types.contains(&RoomType::LivingRoom) && types.contains(&RoomType::Kitchen));
                // The shared wall's length, less a stub at each end.
                let shared = if d.crossed_along_x {
                    a.max[1].min(b.max[1]) - a.min[1].max(b.min[1])
                } else {
                    a.max[0].min(b.max[0]) - a.min[0].max(b.min[0])
                };
                let expected = shared + WALL_THICKNESS_M - 2.0 * OPEN_PLAN_STUB_M;
                assert!((d.width_m - expected).abs() < 1e-6, "seed {seed}: {d:?}, shared {shared}");
                // Open from floor to ceiling across its width; the stubs stand.
                for (u, z) in [(0.0, 0.3), (d.width_m / 2.0 - 0.05, 2.4), (-(d.width_m / 2.0 - 0.05), 1.0)] {
                    let p = if d.crossed_along_x {
                        Point3::new(d.centre.x, d.centre.y + u, a.floor_height_m + z)
                    } else {
                        Point3::new(d.centre.x + u, d.centre.y, a.floor_height_m + z)
                    };
                    assert!(!structure_at(&s, &p), "seed {seed}: wall at {p:?} in {d:?}");
                }
                // Nothing hangs on the wall that is gone.
                let along =
                    |p: &Point3<f64>| if d.crossed_along_x { p.y - d.centre.y } else { p.x - d.centre.x };
                let across =
                    |p: &Point3<f64>| if d.crossed_along_x { p.x - d.centre.x } else { p.y - d.centre.y };
                for o in s.objects.iter().filter(|o| o.room == d.rooms.0 || o.room == d.rooms.1) {
                    if o.on_wall && across(&o.centre).abs() < 0.3 {
                        assert!(
                            along(&o.centre).abs() > d.width_m / 2.0,
                            "seed {seed}: {o:?} hangs in {d:?}"
                        );
                    }
                }
            }
        }
    }
    assert!(
        living_kitchen >= 4,
        "living room and kitchen open to each other where side by side: {living_kitchen}"
    );
}
