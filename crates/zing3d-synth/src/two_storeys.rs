//! Two-storey houses end to end: the scene, the camera's climb, the truth and a rendered view of the
//! flight.

use zing3d_geometry::nalgebra::Point3;

use crate::layout::{CEILING_M, LayoutConfig, STOREY_M, generate};
use crate::render::{RenderConfig, Renderer};
use crate::scene::Scene;
use crate::sensor::SensorModel;
use crate::trajectory::{CAMERA_HEIGHT_M, camera_pose, trajectory};
use crate::truth::{Seen, scene_truth};

fn house(seed: u64, rooms: usize) -> Scene {
    generate(&LayoutConfig { seed, rooms, floors: 2, ..LayoutConfig::default() })
}

/// The height of the highest structure surface under a point (floors, slab, landings, treads).
fn surface_under(scene: &Scene, p: &Point3<f64>) -> Option<f64> {
    scene
        .cuboids
        .iter()
        .filter(|c| c.instance == 0 && c.yaw_rad == 0.0)
        .filter(|c| (p.x - c.centre.x).abs() <= c.half.x && (p.y - c.centre.y).abs() <= c.half.y)
        .map(|c| c.top())
        .filter(|&t| t <= p.z)
        .fold(None, |m: Option<f64>, t| Some(m.map_or(t, |m| m.max(t))))
}

/// Whether a point is inside any solid (furniture parts included).
fn in_solid(scene: &Scene, p: &Point3<f64>) -> bool {
    scene.cuboids.iter().any(|c| {
        let (s, co) = c.yaw_rad.sin_cos();
        let d = p - c.centre;
        let (lx, ly) = (co * d.x + s * d.y, -s * d.x + co * d.y);
        lx.abs() < c.half.x && ly.abs() < c.half.y && d.z.abs() < c.half.z
    })
}

#[test]
fn two_storeys_share_a_footprint_and_a_stair_joins_them() {
    for (seed, rooms) in [(1, 4), (2, 2), (3, 5), (4, 8), (5, 3)] {
        let s = house(seed, rooms);
        assert_eq!(s.floors(), 2, "seed {seed}");
        assert_eq!(s.rooms.len(), 2 * rooms);
        for (i, r) in s.rooms.iter().enumerate() {
            assert_eq!(r.index, i);
            let upper = i >= rooms;
            assert_eq!(r.floor, u32::from(upper));
            assert_eq!(r.floor_height_m, if upper { STOREY_M } else { 0.0 });
            assert_eq!(r.centre().z, r.floor_height_m);
            // The same grid of rooms on both storeys.
            let twin = &s.rooms[i % rooms];
            assert_eq!((r.min, r.max), (twin.min, twin.max));
        }
        // Doors join rooms of one storey, at its floor height.
        for d in &s.doors {
            let (a, b) = (&s.rooms[d.rooms.0], &s.rooms[d.rooms.1]);
            assert_eq!(a.floor, b.floor);
            assert_eq!(d.centre.z, a.floor_height_m);
        }
        assert_eq!(s.stairs.len(), 1);
        let st = &s.stairs[0];
        assert_eq!((st.lower_floor, st.upper_floor), (0, 1));
        assert_eq!((st.bottom.z, st.top.z), (0.0, STOREY_M));
        assert!((st.width_m - 1.0).abs() < 0.1);
        assert_eq!(s.rooms[st.lower_room].floor, 0);
        assert_eq!(s.rooms[st.upper_room].floor, 1);
        // The landings lie outside every room (the stairwell is not a room), their doors on the walls
        // of the rooms they open into.
        for p in [st.bottom, st.top, st.flight_start, st.flight_end] {
            assert!(s.rooms.iter().all(|r| !r.contains_xy(p.x, p.y)), "seed {seed}: {p}");
        }
        for (door, room) in [(st.lower_door, st.lower_room), (st.upper_door, st.upper_room)] {
            let r = &s.rooms[room];
            assert!(door.x > r.min[0] + 0.45 && door.x < r.max[0] - 0.45 && (door.y - r.min[1]).abs() < 0.1);
            assert_eq!(door.z, r.floor_height_m);
        }
        // 14 or 15 comfortable steps.
        let riser = (st.flight_end.z - st.flight_start.z) / st.risers as f64;
        assert!((14..=15).contains(&st.risers) && (0.18..=0.2).contains(&riser));
        // Objects: the upper storey's stand on its floor or above, numbered after the ground's, in
        // upper rooms; the ground's stay below its ceiling.
        for o in &s.objects {
            let r = &s.rooms[o.room];
            let bottom = o.centre.z - o.half.z;
            if r.floor == 1 {
                assert!(bottom >= STOREY_M - 1e-9, "seed {seed}: {} at {bottom}", o.label);
            } else {
                assert!(o.centre.z + o.half.z <= CEILING_M + 1e-9);
            }
            if let Some(p) = o.resting_on {
                assert_eq!(s.object(p).map(|p| p.room), Some(o.room));
            }
        }
        assert!(s.objects.iter().any(|o| s.rooms[o.room].floor == 1));
        for (i, o) in s.objects.iter().enumerate() {
            assert_eq!(o.id as usize, i + 1);
        }
        let t = scene_truth(&s, &Seen::default());
        t.validate().expect("valid truth");
        assert_eq!(t.num_floors(), 2);
        assert_eq!(t.floors[1].floor_height_m, STOREY_M);
        assert_eq!(t.stairs.len(), 1);
        assert!(t.rooms.iter().all(|r| r.polygon.iter().all(|p| p[2] == f64::from(r.floor) * STOREY_M)));
        assert!(t.doorways.iter().all(|d| {
            let f = t.room(d.rooms[0]).map(|r| r.floor);
            d.position[2] == f64::from(f.unwrap_or(0)) * STOREY_M
        }));
        assert!(t.doorways.iter().any(|d| d.position[2] == STOREY_M));
        let back = zing3d_eval::SceneTruth::from_json_str(&t.to_json_string().expect("finite"));
        assert_eq!(back.expect("round trip"), t);
    }
}

#[test]
fn the_camera_climbs_the_stairs_and_never_enters_a_solid() {
    for (seed, rooms) in [(1, 4), (2, 2), (3, 5), (4, 8), (6, 3)] {
        let s = house(seed, rooms);
        // 100 frames per room (the default 300 of a two-storey house of 4 rooms a floor keep steps
        // under 0.6 m, as a one-storey house's 150 do).
        let frames = 100 * rooms;
        let poses = trajectory(&s, frames, seed);
        assert_eq!(poses.len(), frames);
        let zs: Vec<f64> = poses.iter().map(|p| p.translation.vector.z).collect();
        let (lo, hi) = zs.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &z| (a.min(z), b.max(z)));
        assert!(hi - lo > 2.5, "seed {seed}: camera heights {lo:.2}..{hi:.2}");
        let st = &s.stairs[0];
        for (f, w) in poses.windows(2).enumerate() {
            let (a, b) = (Point3::from(w[0].translation.vector), Point3::from(w[1].translation.vector));
            let step = (b - a).norm();
            assert!(step < 0.5, "seed {seed}: frame {f}: step {step:.2} m");
            // Nothing solid between consecutive cameras.
            for k in 0..=8 {
                let p = a + (b - a) * (f64::from(k) / 8.0);
                assert!(!in_solid(&s, &p), "seed {seed}: frame {f}: in a solid at {p}");
            }
        }
        for (f, p) in poses.iter().enumerate() {
            let c = Point3::from(p.translation.vector);
            let in_room = s.room_at(&c).is_some();
            let in_well = st.surface_at(c.x, c.y).is_some();
            // In a room, or in the stairwell (on a landing or over the flight), or in a doorway.
            let in_door =
                [st.lower_door, st.upper_door].iter().chain(s.doors.iter().map(|d| &d.centre)).any(|d| {
                    (c.x - d.x).abs() <= 0.5 && (c.y - d.y).abs() <= 0.5 && c.z > d.z && c.z < d.z + 2.1
                });
            assert!(in_room || in_well || in_door, "seed {seed}: frame {f} at {c} is nowhere");
            let under = surface_under(&s, &c).expect("a surface under every camera");
            let above = c.z - under;
            assert!((0.9..=1.6).contains(&above), "seed {seed}: frame {f}: {above:.2} m above the surface");
            if let Some(surface) = st.surface_at(c.x, c.y) {
                assert!((surface - under).abs() < 1e-9, "seed {seed}: the steps are where the stair says");
            }
        }
        if rooms == 4 {
            let default = trajectory(&s, 2 * crate::FRAMES_PER_STOREY, seed);
            assert!(
                default.windows(2).all(|w| (w[1].translation.vector - w[0].translation.vector).norm() < 0.6)
            );
        }
        // It ends upstairs, having seen every room.
        assert!(zs[frames - 1] > STOREY_M);
        for r in &s.rooms {
            assert!(
                poses.iter().any(|p| r.contains(&Point3::from(p.translation.vector))),
                "room {}",
                r.index
            );
        }
    }
}

#[test]
fn a_view_up_the_flight_has_sane_depth() {
    let s = house(1, 4);
    let st = &s.stairs[0];
    let k = zing3d_geometry::PinholeIntrinsics::from_hfov(160, 120, 70f64.to_radians()).expect("valid");
    let d = st.direction();
    let yaw = d.y.atan2(d.x);
    let renderer =
        Renderer::new(&s, RenderConfig { sensor: SensorModel::ideal(), ..RenderConfig::default() });
    let from_bottom =
        camera_pose(st.bottom + zing3d_geometry::nalgebra::Vector3::z() * CAMERA_HEIGHT_M, yaw, 0.3);
    let from_top = camera_pose(
        st.top + zing3d_geometry::nalgebra::Vector3::z() * CAMERA_HEIGHT_M,
        yaw + std::f64::consts::PI,
        0.5,
    );
    for (name, pose) in [("up the flight", from_bottom), ("down from the top landing", from_top)] {
        let view = renderer.render(&k, &pose, 0);
        let valid: Vec<f32> = view.exact_depth_m.iter().copied().filter(|&z| z > 0.0).collect();
        assert!(
            valid.len() * 10 > view.exact_depth_m.len() * 9,
            "{name}: {} of {} pixels",
            valid.len(),
            view.exact_depth_m.len()
        );
        let near = valid.iter().copied().fold(f32::INFINITY, f32::min);
        let far = valid.iter().copied().fold(0.0, f32::max);
        assert!(near >= 0.1 && far < 8.0, "{name}: depth {near}..{far}");
        // Steps at several depths: the flight is seen, not a flat wall.
        let mut rows: Vec<f32> = (0..120).map(|v| view.exact_depth_m[v * 160 + 80]).collect();
        rows.dedup_by(|a, b| (*a - *b).abs() < 0.05);
        assert!(rows.len() > 5, "{name}: {rows:?}");
    }
}
