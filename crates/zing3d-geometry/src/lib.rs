//! Camera geometry and point-cloud primitives for zing3d.
//!
//! # Concepts
//! - **Frames.** Every pose is `world_from_camera` ([`Pose`]), a rigid transform in metres whose camera
//!   axes are OpenCV's: x right, y down, z forward. Other conventions (OpenGL/Habitat, the ZING-3D paper's
//!   X-right/Y-forward/Z-down) are converted once, at the dataset reader, with [`world_from_camera_cv`].
//! - **Gravity.** Which world axis is up depends on the dataset ([`WorldUp`]); nothing here assumes +Z.
//! - **Pixels.** [`PinholeIntrinsics`] uses pixel-centre coordinates: the top-left pixel's centre is (0, 0).
//! - **Depth.** [`DepthImage`] holds z-depth in metres with `0.0` for invalid pixels.
//! - **A frame** ([`Frame`]) is one posed RGB-D view: colour, depth, intrinsics, `world_from_camera`;
//!   the dataset readers make them, the engine consumes them.
//!
//! # Implementation
//! Back-projection precomputes per-column and per-row ray slopes, so a point costs a few multiply-adds;
//! [`integrate_depth`] fuses back-projection with voxel downsampling ([`VoxelGrid`], an open-addressing
//! hash grid) and never materialises the full-resolution cloud. Neighbour queries use a static
//! [`KdTree`]. Clouds store `f32` points; boxes and poses use `f64`.
//!
//! This crate does no file or network IO except encoding PLY to and from caller-provided streams.
//!
//! # Features
//! - `rgbd` (default): [`Frame`], back-projection and projection with colour, and depth fused into
//!   voxels, with the `image` crate's RGB buffers. Without it the crate has no image codec: clouds,
//!   boxes, poses, intrinsics, voxel grids, neighbours, traversability and PLY, as the graph needs.
#![deny(missing_docs)]

#[cfg(feature = "rgbd")]
mod backproject;
mod boxes;
mod centroid;
mod cloud;
mod error;
#[cfg(feature = "rgbd")]
mod frame;
mod image;
#[cfg(feature = "rgbd")]
mod integrate;
mod intrinsics;
mod neighbors;
mod outliers;
mod ply;
mod pose;
mod traversability;
mod voxel;

#[cfg(feature = "rgbd")]
pub use backproject::{
    BackProjectOptions, ColorSource, DepthRange, back_project, project_points, reprojection_residuals,
};
pub use boxes::{Aabb, GravityBox};
pub use centroid::{
    coordinate_median, mean_centroid, robust_centroid, trimmed_mean_centroid, weighted_robust_centroid,
};
pub use cloud::PointCloud;
pub use error::{GeometryError, Result};
#[cfg(feature = "rgbd")]
pub use frame::Frame;
pub use image::{DepthImage, DepthStats, Mask, PixelRect};
#[cfg(feature = "rgbd")]
pub use integrate::{integrate_depth, integrate_depth_within};
pub use intrinsics::{
    MAX_FOCAL_LENGTH_PER_SIDE, MIN_FOCAL_LENGTH_PER_SIDE, PRINCIPAL_POINT_MARGIN_SIDES, PinholeIntrinsics,
};
pub use neighbors::{KdTree, Neighbor, closest_points_distance};
pub use outliers::{
    euclidean_clusters, largest_cluster_indices, major_cluster_indices, statistical_outlier_indices,
};
pub use ply::{PlyContent, PlyEncoding, read_ply, write_ply, write_ply_content};
pub use pose::{
    CameraConvention, MAX_TRANSLATION_M, Pose, ROTATION_ORTHONORMALITY_TOLERANCE, WorldUp, interpolate_pose,
    nearest_rotation, pose_from_matrix, pose_from_row_major, pose_from_translation_quaternion,
    world_from_camera_cv,
};
pub use traversability::{Traversability, point_in_polygon, squared_distance_transform, storey_of_height};
pub use voxel::{VoxelGrid, voxel_downsample, voxel_downsample_capped};

/// Re-export of the linear-algebra crate used in this API.
pub use nalgebra;
