//! Habitat dumps: OpenGL axes, the 1.5 m sensor height, and per-instance clouds.

use std::collections::HashMap;

use zing3d_geometry::{Aabb, BackProjectOptions, Mask, back_project};

use crate::open;

#[test]
fn mp3d_instances_back_project_to_plausible_clouds() {
    let d = open("habitat_views");
    let mut checked_frames = 0;
    for i in 0..d.len() {
        let f = d.load(i).unwrap();
        let Some(ids) = &f.instances else { continue };
        checked_frames += 1;
        let mut pixels: HashMap<u32, usize> = HashMap::new();
        for &id in ids {
            *pixels.entry(id).or_default() += 1;
        }
        let mut big = 0;
        let mut small_objects = 0;
        for (&id, &n) in &pixels {
            if id == 0 || n < 2_000 {
                continue;
            }
            let mask =
                Mask::from_vec(f.depth.width(), f.depth.height(), ids.iter().map(|&x| x == id).collect())
                    .unwrap();
            let opts = BackProjectOptions {
                depth_range: zing3d_geometry::DepthRange { min_m: 0.05, max_m: 30.0 },
                pixel_stride: 1,
            };
            let cloud = back_project(&f.depth, &f.intrinsics, &f.world_from_camera, None, Some(&mask), &opts)
                .unwrap();
            if cloud.len() < 1_000 {
                continue;
            }
            big += 1;
            let b = Aabb::from_points(&cloud.points).unwrap();
            let e = b.extent();
            // No instance of a house is larger than 20 m along any axis.
            assert!(e.max() < 20.0, "{}: instance {id} spans {e:?}", f.name);
            if e.max() < 3.0 {
                small_objects += 1;
                // Furniture-sized instances are also thicker than a millimetre in two axes.
                let mut s = [e.x, e.y, e.z];
                s.sort_by(f64::total_cmp);
                assert!(s[1] > 0.02, "{}: instance {id} is degenerate: {e:?}", f.name);
            }
        }
        assert!(big >= 5, "{}: only {big} sizeable instances", f.name);
        assert!(small_objects >= 2, "{}: no furniture-sized instance", f.name);
    }
    assert_eq!(checked_frames, 2, "the two MP3D views carry instance ids");
}

#[test]
fn cameras_stand_1_5_m_above_the_agent_and_see_the_floor_below() {
    // The sensor is 1.5 m above the agent; the lowest surface a view sees (the floor) must then lie about
    // 1.5 m below the camera along +Y. A wrong up axis or OpenGL conversion puts it above or sideways.
    let d = open("habitat_views");
    let opts = BackProjectOptions {
        depth_range: zing3d_geometry::DepthRange { min_m: 0.05, max_m: 50.0 },
        pixel_stride: 2,
    };
    let mut views_with_floor = 0;
    for i in 0..d.len() {
        let f = d.load(i).unwrap();
        let state: serde_json::Value = serde_json::from_str(
            &std::fs::read_to_string(d.root().join(format!("{}-state.json", f.name))).unwrap(),
        )
        .unwrap();
        let agent_y = state["pos"][1].as_f64().unwrap();
        let camera_y = f.world_from_camera.translation.vector.y;
        assert!((camera_y - agent_y - 1.5).abs() < 1e-9);
        let cloud = back_project(&f.depth, &f.intrinsics, &f.world_from_camera, None, None, &opts).unwrap();
        let mut ys: Vec<f64> = cloud.points.iter().map(|p| f64::from(p.y)).collect();
        ys.sort_by(f64::total_cmp);
        let floor = ys[ys.len() / 100];
        let drop = camera_y - floor;
        if (1.4..1.8).contains(&drop) {
            views_with_floor += 1;
        }
        // Whatever the view, half the points are not above the camera by more than the room height.
        assert!(
            ys[ys.len() / 2] - camera_y < 2.0,
            "{}: median height {} above the camera",
            f.name,
            ys[ys.len() / 2] - camera_y
        );
    }
    assert!(views_with_floor >= 3, "only {views_with_floor} views see a floor 1.4-1.8 m below the camera");
}
