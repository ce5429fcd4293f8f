//! Fixtures built in memory for unit tests: a frame (depth in metres, intrinsics and pose; black
//! colour), box-shaped surface samples and graph nodes over them.

use image::RgbImage;
use zing3d_geometry::nalgebra::Point3;
use zing3d_geometry::{DepthImage, Frame, PinholeIntrinsics, PointCloud, Pose, WorldUp};
use zing3d_graph::ObjectNode;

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

/// A box-shaped surface sample, 2 cm apart: points on the faces selected by `faces` (x-, x+, y-, y+, z+).
pub(crate) fn shell(min: [f32; 3], max: [f32; 3], faces: [bool; 5]) -> PointCloud {
    let mut pts = Vec::new();
    let step = 0.02f32;
    let n = |a: f32, b: f32| ((b - a) / step).round() as i32;
    for i in 0..=n(min[0], max[0]) {
        for j in 0..=n(min[1], max[1]) {
            for k in 0..=n(min[2], max[2]) {
                let p = [min[0] + i as f32 * step, min[1] + j as f32 * step, min[2] + k as f32 * step];
                let on = [
                    faces[0] && i == 0,
                    faces[1] && i == n(min[0], max[0]),
                    faces[2] && j == 0,
                    faces[3] && j == n(min[1], max[1]),
                    faces[4] && k == n(min[2], max[2]),
                ];
                if on.iter().any(|&b| b) {
                    pts.push(Point3::new(p[0], p[1], p[2]));
                }
            }
        }
    }
    PointCloud::from_points(pts)
}

/// A furniture node of `label` over `cloud`, sourced from object 1 of `chunk` (z up).
pub(crate) fn node(label: &str, cloud: PointCloud, chunk: u32) -> ObjectNode {
    let mut n = ObjectNode::from_cloud(label, cloud, WorldUp::z_up()).unwrap();
    n.category = "furniture".into();
    n.sources.insert(zing3d_graph::ChunkSource { chunk, chunk_object: 1 });
    n
}

/// `n` with an observation in frame `frame` of chunk 3 (where the tests' nodes come from).
pub(crate) fn seen_in(mut n: ObjectNode, frame: u32) -> ObjectNode {
    n.observations.push(zing3d_graph::Observation {
        chunk: 3,
        frame_index: frame,
        frame_name: format!("{frame}"),
        bbox_px: [0.0; 4],
        mask_pixels: 100,
        num_points: 100,
    });
    n
}
