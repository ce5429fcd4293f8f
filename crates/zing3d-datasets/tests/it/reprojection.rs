//! Poses, intrinsics and depth scale checked together: back-project frame A, project into frame B and
//! compare with B's depth. A wrong axis convention or depth scale fails these loudly.

use zing3d_geometry::{CameraConvention, world_from_camera_cv};

use crate::{open, reprojection_median};

/// Index in the reader's list of the frame the dataset itself numbers `n` (7-Scenes holds every 5th frame).
fn by_number(d: &zing3d_datasets::Dataset, n: usize) -> usize {
    d.entries().iter().position(|e| e.source_index == n).unwrap_or_else(|| panic!("no frame numbered {n}"))
}

/// Checks frames `a` -> `b`, numbered as the dataset numbers them.
fn check(name: &str, a: usize, b: usize, limit_m: f32) -> f32 {
    let d = open(name);
    let (fa, fb) = (d.load(by_number(&d, a)).unwrap(), d.load(by_number(&d, b)).unwrap());
    let (median, n) = reprojection_median(&fa, &fb);
    eprintln!("{name} {a}->{b}: median reprojection error {:.2} mm over {n} pixels", median * 1000.0);
    assert!(n > 5_000, "{name}: only {n} pixels overlap");
    assert!(median < limit_m, "{name} {a}->{b}: median reprojection error {median:.4} m exceeds {limit_m} m");
    // The same frames with the poses misread as OpenGL axes must be far worse.
    let mut wrong_a = fa.clone();
    let mut wrong_b = fb.clone();
    wrong_a.world_from_camera =
        world_from_camera_cv(&fa.world_from_camera.to_homogeneous(), CameraConvention::OpenGl).unwrap();
    wrong_b.world_from_camera =
        world_from_camera_cv(&fb.world_from_camera.to_homogeneous(), CameraConvention::OpenGl).unwrap();
    let wrong = zing3d_geometry::reprojection_residuals(
        &wrong_a.depth,
        &wrong_a.intrinsics,
        &wrong_a.world_from_camera,
        &wrong_b.depth,
        &wrong_b.intrinsics,
        &wrong_b.world_from_camera,
        2,
    )
    .unwrap();
    // Only a pair with real relative rotation tells the conventions apart.
    let relative = fa.world_from_camera.inverse() * fb.world_from_camera;
    if wrong.len() > 1000 && relative.rotation.angle() > 2.5f64.to_radians() {
        let wrong_median = crate::median(wrong);
        assert!(
            wrong_median > 2.0 * median.max(0.005),
            "{name}: OpenGL reading gives {wrong_median} vs {median}"
        );
    }
    median
}

#[test]
fn replica_frames_0_to_3_reproject_under_1cm() {
    check("replica_office0", 0, 3, 0.01);
}

#[test]
fn seven_scenes_frames_0_to_20_reproject_under_1cm() {
    // frame-000000 -> frame-000020 (the sample keeps every 5th frame, so these are entries 0 and 4).
    check("7scenes_redkitchen", 0, 20, 0.01);
    // A wider baseline (frame 0 -> 100, 17 degrees, 0.5 m) stays at the level of Kinect depth noise.
    check("7scenes_redkitchen", 0, 100, 0.025);
}

#[test]
fn icl_living_room_frames_0_to_40_reproject_under_3cm() {
    check("icl_livingroom1", 0, 40, 0.03);
}

#[test]
fn redwood_and_3dmatch_reproject() {
    check("redwood_rgbd", 0, 4, 0.03);
    check("3dmatch_studyroom", 0, 1, 0.03);
    check("3dmatch_studyroom", 0, 2, 0.03);
}

#[test]
fn wrong_depth_scale_fails_the_check() {
    let d = open("replica_office0");
    let (a, mut b) = (d.load(0).unwrap(), d.load(3).unwrap());
    let scaled: Vec<f32> = b.depth.as_slice().iter().map(|v| v * 1.1).collect();
    b.depth = zing3d_geometry::DepthImage::from_metres(b.depth.width(), b.depth.height(), scaled).unwrap();
    let (median, _) = reprojection_median(&a, &b);
    assert!(median > 0.05, "a 10% depth scale error must show: {median}");
}
