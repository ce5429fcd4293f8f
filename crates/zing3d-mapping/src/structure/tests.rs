//! Tests of the structure model: floors, ceilings, walls, storeys, the saved state.

use super::*;
use zing3d_geometry::nalgebra::{Translation3, UnitQuaternion};
use zing3d_geometry::{PinholeIntrinsics, Pose};

/// A z-up box room 6 x 6 x 2.6 m seen by a camera at 1.4 m, by ray casting (planar depth).
fn room_frame(yaw: f64, pitch: f64) -> Frame {
    room_frame_at(yaw, pitch, [0.0, 0.0], 0.0, true)
}

/// [`room_frame`] with the camera at `xy`, 1.4 m above a floor at `floor_m` (the room 2.6 m
/// high), looking at nothing (depth all invalid) unless `sees`.
fn room_frame_at(yaw: f64, pitch: f64, xy: [f64; 2], floor_m: f64, sees: bool) -> Frame {
    let (w, h) = (160u32, 120u32);
    let k = PinholeIntrinsics::new(w, h, 100.0, 100.0, 79.5, 59.5).unwrap();
    // Camera looking along +x (yaw about z), pitched down; OpenCV axes: x right, y down, z forward.
    let base = Rotation3::from_matrix_unchecked(zing3d_geometry::nalgebra::Matrix3::new(
        0.0, 0.0, 1.0, -1.0, 0.0, 0.0, 0.0, -1.0, 0.0,
    ));
    let rot = Rotation3::from_axis_angle(&Vector3::z_axis(), yaw)
        * base
        * Rotation3::from_axis_angle(&Vector3::x_axis(), -pitch);
    let pose = Pose::from_parts(
        Translation3::new(xy[0], xy[1], floor_m + 1.4),
        UnitQuaternion::from_rotation_matrix(&rot),
    );
    let mut d = vec![0f32; (w * h) as usize];
    for v in 0..h {
        for u in 0..w {
            let ray_c = k.unproject(f64::from(u), f64::from(v), 1.0).coords;
            let ray = pose.rotation * ray_c;
            let o = pose.translation.vector;
            let mut t = f64::INFINITY;
            for (axis, lo, hi) in [(0usize, -3.0, 3.0), (1, -3.0, 3.0), (2, floor_m, floor_m + 2.6)] {
                for plane in [lo, hi] {
                    if ray[axis].abs() > 1e-9 {
                        let s = (plane - o[axis]) / ray[axis];
                        if s > 0.0 {
                            t = t.min(s);
                        }
                    }
                }
            }
            // A 0.8 m table top (1 x 1 m) in front of the camera.
            if ray.z < 0.0 {
                let s = (floor_m + 0.8 - o.z) / ray.z;
                let p = o + ray * s;
                if (1.0..2.0).contains(&p.x) && (-0.5..0.5).contains(&p.y) {
                    t = t.min(s);
                }
            }
            d[(v * w + u) as usize] = if sees { t as f32 } else { 0.0 };
        }
    }
    crate::test_frame::test_frame(0, d, k, pose)
}

#[test]
fn two_storeys_have_their_own_floor_ceiling_walls_and_map_and_the_climb_is_a_stair() {
    // The ground floor's room (floor 0, ceiling 2.6), a climb along x, the upper room (floor 2.8,
    // ceiling 5.4): cameras walk 1 m in each, looking around; the climb sees nothing.
    let look = |floor: f64, x: f64, i: u32| {
        let yaw = f64::from(i) * std::f64::consts::FRAC_PI_4;
        [room_frame_at(yaw, 0.5, [x, 0.0], floor, true), room_frame_at(yaw, -0.4, [x, 0.0], floor, true)]
    };
    let mut frames: Vec<Frame> = (0..8).flat_map(|i| look(0.0, -1.0 + f64::from(i) * 0.15, i)).collect();
    frames.extend((1..15).map(|i| {
        let s = f64::from(i) / 15.0;
        room_frame_at(0.0, 0.0, [0.1 + 2.0 * s, 0.0], 2.8 * s, false)
    }));
    frames.extend((0..8).flat_map(|i| look(2.8, 2.1 - f64::from(i) * 0.15, i)));
    let mut s = Structure::new(
        StructureConfig { sample_stride: 2, ..Default::default() },
        WorldUp::z_up(),
        StructureState::default(),
    );
    s.observe(&frames);
    let storeys = s.storeys();
    assert_eq!(storeys.len(), 2, "{storeys:?}");
    assert!(storeys[0].floor_m.abs() < 0.04 && (storeys[1].floor_m - 2.8).abs() < 0.04, "{storeys:?}");
    let ceiling = |k: usize| storeys[k].ceiling_m.expect("ceiling");
    assert!((ceiling(0) - 2.6).abs() < 0.04 && (ceiling(1) - 5.4).abs() < 0.04, "{storeys:?}");
    // Each storey's floor, ceiling and walls are structure; the air and the table upstairs are not.
    assert!(s.is_structural(&Point3::new(1.0, 1.0, 2.81)));
    assert!(s.is_structural(&Point3::new(1.0, 1.0, 5.39)));
    assert!(s.is_structural(&Point3::new(2.97, 2.0, 4.0)));
    assert!(!s.is_structural(&Point3::new(0.5, 0.5, 4.2)));
    assert!(!s.is_structural(&Point3::new(1.5, 0.0, 3.6)));
    assert_eq!(s.storey_at(4.2), 1);
    assert_eq!(s.storey_at(1.0), 0);
    // Walls rise above furniture from each storey's own floor.
    assert!((s.wall_top_at(3.5).expect("floor") - (storeys[1].floor_m + 2.1)).abs() < 1e-9);
    // Each storey has its map at its own floor, with free floor.
    for (k, storey) in storeys.iter().enumerate() {
        let t = s.traversability_on(k, 0.1, 1.2).expect("map");
        assert_eq!(t.floor_m, storey.floor_m);
        assert!(t.cells.values().filter(|free| **free).count() > 500, "storey {k}");
    }
    assert!(s.traversability_on(2, 0.1, 1.2).is_none());
    let stairs = s.stairs();
    assert_eq!(stairs.len(), 1, "{stairs:?}");
    assert_eq!((stairs[0].lower, stairs[0].upper), (0, 1));
    assert!(stairs[0].bottom[0] < stairs[0].top[0], "{stairs:?}");
    // The state round-trips, storeys and stairs included.
    let again = Structure::new(s.config, WorldUp::z_up(), s.state());
    assert_eq!(again.storeys(), storeys);
    assert_eq!(again.stairs(), stairs);
}

#[test]
fn a_state_saved_with_fewer_height_bins_loads_padded() {
    let mut col = Column::default();
    col.add(3, true);
    col.add(3, false);
    let mut v = serde_json::to_value(col).expect("json");
    v["once"] = serde_json::json!([8, 0, 0, 0]);
    v["twice"] = serde_json::json!([8, 0, 0, 0]);
    v.as_object_mut().expect("object").remove("above");
    let old: Column = serde_json::from_value(v.clone()).expect("loads");
    assert!(old.has(3) && !old.above_near(3));
    v["once"] = serde_json::json!(vec![0u64; 9]);
    assert!(serde_json::from_value::<Column>(v).is_err());
}

#[test]
fn learns_floor_ceiling_and_walls_of_a_room_but_not_a_table() {
    let frames: Vec<Frame> = (0..8)
        .flat_map(|i| {
            let yaw = f64::from(i) * std::f64::consts::FRAC_PI_4;
            [room_frame(yaw, 0.5), room_frame(yaw, -0.4)]
        })
        .collect();
    let mut s = Structure::new(
        StructureConfig { sample_stride: 1, ..Default::default() },
        WorldUp::z_up(),
        StructureState::default(),
    );
    s.observe(&frames);
    let floor = s.floor_m().expect("floor");
    let ceiling = s.ceiling_m().expect("ceiling");
    assert!(floor.abs() < 0.04, "floor {floor}");
    assert!((ceiling - 2.6).abs() < 0.04, "ceiling {ceiling}");
    assert!(s.wall_cells() > 100, "{} wall cells", s.wall_cells());
    assert!(s.is_structural(&Point3::new(1.0, 1.0, 0.01)));
    // A wall point (away from the part of the wall that the table hides from the camera).
    assert!(s.is_structural(&Point3::new(2.97, 2.0, 1.2)));
    assert!(s.is_structural(&Point3::new(-2.97, -1.0, 0.5)));
    // The table top and a point in mid-air are not structure.
    assert!(!s.is_structural(&Point3::new(1.5, 0.0, 0.8)));
    assert!(!s.is_structural(&Point3::new(0.5, 0.5, 1.2)));
    // 8 cm above the floor is off it at the model's margin, on it within a wider band (absence's);
    // the table top is off it either way.
    assert!(!s.is_structural(&Point3::new(1.0, 1.0, 0.08)));
    assert!(s.is_structural_within(&Point3::new(1.0, 1.0, 0.08), 0.1));
    assert!(!s.is_structural_within(&Point3::new(1.5, 0.0, 0.8), 0.1));
    // An object lying mostly on the floor (a rug) keeps its points.
    let rug: Vec<Point3<f32>> = (0..50).map(|i| Point3::new(0.5 + i as f32 * 0.01, 0.0, 0.01)).collect();
    assert_eq!(s.keep_indices(&rug).0.len(), 50);
    let mut chair = rug.clone();
    chair.extend((0..100).map(|i| Point3::new(0.5, 0.0, 0.1 + i as f32 * 0.008)));
    assert_eq!(s.keep_indices(&chair).0.len(), 100);
    // A mug on a table top: the top's points around it are the support; a chair's seat is not.
    let mut mug: Vec<Point3<f32>> = Vec::new();
    for i in 0..20 {
        for j in 0..20 {
            mug.push(Point3::new(1.2 + i as f32 * 0.02, -0.2 + j as f32 * 0.02, 0.8));
        }
    }
    let top = mug.len();
    for k in 0..8 {
        for a in 0..24 {
            let t = a as f32 / 24.0 * std::f32::consts::TAU;
            mug.push(Point3::new(1.4 + 0.04 * t.cos(), 0.0 + 0.04 * t.sin(), 0.82 + k as f32 * 0.012));
        }
    }
    let drop = s.support_surface_indices(&mug);
    assert!(drop.len() >= top * 9 / 10 && drop.iter().all(|&i| i < top + 24), "{} of {top}", drop.len());
    let mut chair: Vec<Point3<f32>> = Vec::new();
    for i in 0..25 {
        for j in 0..25 {
            chair.push(Point3::new(i as f32 * 0.02, j as f32 * 0.02, 0.45));
            chair.push(Point3::new(i as f32 * 0.02, 0.5, 0.47 + j as f32 * 0.02));
        }
    }
    assert!(s.support_surface_indices(&chair).is_empty());
    // The state round-trips.
    let again = Structure::new(s.config, WorldUp::z_up(), s.state());
    assert_eq!(again.state(), s.state());
    assert!(again.is_structural(&Point3::new(1.0, 1.0, 0.01)));
}

#[test]
fn the_four_walls_are_straight_lines_that_mark_the_wall_without_its_cells() {
    let frames: Vec<Frame> =
        (0..8).map(|i| room_frame(f64::from(i) * std::f64::consts::FRAC_PI_4, 0.0)).collect();
    let mut s = Structure::new(
        StructureConfig { sample_stride: 2, ..Default::default() },
        WorldUp::z_up(),
        StructureState::default(),
    );
    s.observe(&frames);
    assert_eq!(s.wall_lines(), 4, "{:?}", s.state.wall_lines);
    for l in &s.state.wall_lines {
        // The room's walls lie at +-3 m along x or y.
        let axis = if l.normal[0].abs() > l.normal[1].abs() { l.normal[0] } else { l.normal[1] };
        assert!(((l.offset / axis).abs() - 3.0).abs() < 0.02, "{l:?}");
    }
    // Without the wall cells (a wall the column test missed), the lines still mark the wall
    // 2 cm off it, not a point 10 cm in front of it, and nothing below the floor.
    let mut state = s.state();
    state.walls.clear();
    let lines_only = Structure::new(s.config, WorldUp::z_up(), state.clone());
    assert!(lines_only.is_structural(&Point3::new(2.98, 1.0, 1.0)));
    assert!(lines_only.is_structural(&Point3::new(-1.5, -2.98, 0.4)));
    assert!(!lines_only.is_structural(&Point3::new(2.9, 1.0, 1.0)));
    assert!(!lines_only.is_structural(&Point3::new(0.0, 0.0, 1.0)));
    // Switched off, there are none.
    let mut off = Structure::new(
        StructureConfig { wall_lines: false, sample_stride: 2, ..Default::default() },
        WorldUp::z_up(),
        StructureState::default(),
    );
    off.observe(&frames);
    assert_eq!(off.wall_lines(), 0);
}

#[test]
fn structure_settings_out_of_range_are_refused_by_their_path() {
    crate::config::assert_refuses(
        StructureConfig::validate,
        &[
            ("structure.wall_fill", &|c| c.wall_fill = 1.5),
            ("structure.wall_fill", &|c| c.wall_fill = f64::NAN),
            ("structure.cell_m", &|c| c.cell_m = 0.0),
            ("structure.sample_stride", &|c| c.sample_stride = 0),
            ("structure.max_depth_m", &|c| c.max_depth_m = f32::NAN),
            ("structure.surface_margin_m", &|c| c.surface_margin_m = -0.01),
            ("structure.keep_object_share", &|c| c.keep_object_share = -0.5),
        ],
    );
}
