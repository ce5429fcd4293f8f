//! A frame built in memory for unit tests: depth in metres, intrinsics and pose; black colour.

use image::RgbImage;
use zing3d_geometry::{DepthImage, Frame, PinholeIntrinsics, Pose};

/// Frame `index` of `k`'s size with depth `depth_m` (row-major), seen from `world_from_camera`.
pub(crate) fn test_frame(
    index: usize,
    depth_m: Vec<f32>,
    k: PinholeIntrinsics,
    world_from_camera: Pose,
) -> Frame {
    let (w, h) = (k.width, k.height);
    Frame {
        index,
        name: format!("f{index}"),
        source_index: index,
        timestamp_s: None,
        color: RgbImage::new(w, h),
        depth: DepthImage::from_metres(w, h, depth_m).expect("test depth matches the intrinsics"),
        intrinsics: k,
        color_intrinsics: None,
        world_from_camera,
        instances: None,
        color_path: "c".into(),
        depth_path: "d".into(),
    }
}
