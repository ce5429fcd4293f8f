//! Lifting: a chunk object's grounded pixels over the chunk's frames become one world-frame cloud.
//!
//! Every view's mask is back-projected with the frame's intrinsics and pose straight into a voxel grid
//! (voxel-downsampled as it goes); the union is cleaned by keeping the largest Euclidean cluster (mask
//! bleed onto a surface behind or beside forms its own cluster) and by statistical outlier removal; the
//! centroid is the geometric median (robust to what bleed is left), and the boxes are fitted to the
//! cleaned cloud.

use serde::{Deserialize, Serialize};
use zing3d_geometry::{
    BackProjectOptions, ColorSource, DepthRange, Frame, PointCloud, VoxelGrid, integrate_depth_within,
    largest_cluster_indices, statistical_outlier_indices,
};

use crate::error::Result;
use crate::grounding::Grounding;

/// Settings of lifting.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct LiftConfig {
    /// Voxel size of object clouds, metres.
    pub voxel_m: f32,
    /// Nearest accepted depth, metres.
    pub min_depth_m: f32,
    /// Farthest accepted depth, metres.
    pub max_depth_m: f32,
    /// Points closer than this are one cluster, in voxels.
    pub cluster_radius_voxels: f32,
    /// Neighbours for statistical outlier removal (0 disables it).
    pub outlier_neighbors: usize,
    /// Standard deviations above the mean neighbour distance that count as outliers.
    pub outlier_std_ratio: f32,
    /// Objects with fewer voxels after cleaning are dropped with a warning.
    pub min_points: usize,
}

impl Default for LiftConfig {
    fn default() -> Self {
        Self {
            voxel_m: 0.02,
            min_depth_m: 0.1,
            max_depth_m: 8.0,
            cluster_radius_voxels: 2.5,
            outlier_neighbors: 8,
            outlier_std_ratio: 2.0,
            min_points: 30,
        }
    }
}

impl LiftConfig {
    /// Checks ranges.
    pub fn validate(&self) -> Result<(), String> {
        if !(self.voxel_m > 0.0 && self.min_depth_m >= 0.0 && self.max_depth_m > self.min_depth_m) {
            return Err(format!("bad lift settings {self:?}"));
        }
        if self.cluster_radius_voxels <= 0.0 {
            return Err("cluster_radius_voxels must be positive".into());
        }
        Ok(())
    }
}

/// One view's contribution.
#[derive(Debug, Clone)]
pub struct LiftedView<'a> {
    /// The frame.
    pub frame: &'a Frame,
    /// Its grounded pixels.
    pub grounding: &'a Grounding,
}

/// The cleaned cloud of a chunk object and the points each view contributed.
#[derive(Debug, Clone)]
pub struct Lifted {
    /// World-frame cloud, voxel-downsampled and cleaned.
    pub cloud: PointCloud,
    /// Pixels that fell in each voxel of `cloud` (its support), aligned with `cloud.points`.
    pub support: Vec<f32>,
    /// Points each view back-projected (before downsampling), in view order.
    pub view_points: Vec<usize>,
    /// Voxels removed as separate clusters or outliers.
    pub removed: usize,
}

/// The views' masks back-projected into one voxel grid, before cleaning.
#[derive(Debug, Clone)]
pub struct Integrated {
    /// World-frame voxel centroids.
    pub cloud: PointCloud,
    /// Pixels that fell in each voxel.
    pub counts: Vec<u32>,
    /// Points each view back-projected (before downsampling), in view order.
    pub view_points: Vec<usize>,
}

/// Lifts the views of one object into a cleaned world-frame cloud, sampling every `pixel_stride`-th
/// pixel (the grid the masks were grounded on): [`integrate`] then [`clean`].
pub fn lift(views: &[LiftedView<'_>], cfg: &LiftConfig, pixel_stride: u32) -> Result<Lifted> {
    let raw = integrate(views, cfg, pixel_stride)?;
    let support = raw.counts.iter().map(|&c| c as f32).collect();
    clean(raw.cloud, support, raw.view_points, cfg)
}

/// Back-projects every view's mask into one voxel grid (voxel-downsampled as it goes).
pub fn integrate(views: &[LiftedView<'_>], cfg: &LiftConfig, pixel_stride: u32) -> Result<Integrated> {
    let mut grid = VoxelGrid::new(cfg.voxel_m)?;
    let options = BackProjectOptions {
        depth_range: DepthRange { min_m: cfg.min_depth_m, max_m: cfg.max_depth_m },
        pixel_stride,
    };
    let mut view_points = Vec::with_capacity(views.len());
    for v in views {
        let f = v.frame;
        let color = ColorSource { image: &f.color, intrinsics: f.color_intrinsics.as_ref() };
        let n = integrate_depth_within(
            &mut grid,
            &f.depth,
            &f.intrinsics,
            &f.world_from_camera,
            Some(&color),
            Some(&v.grounding.mask),
            v.grounding.mask_rect,
            &options,
        )?;
        view_points.push(n);
    }
    Ok(Integrated { cloud: grid.to_cloud(), counts: grid.counts(), view_points })
}

/// Cleans a voxel cloud with its support (aligned with its points): keeps the largest Euclidean
/// cluster, then drops statistical outliers.
pub fn clean(
    raw: PointCloud,
    support: Vec<f32>,
    view_points: Vec<usize>,
    cfg: &LiftConfig,
) -> Result<Lifted> {
    let before = raw.len();
    if raw.is_empty() {
        return Ok(Lifted { cloud: raw, support: Vec::new(), view_points, removed: 0 });
    }
    let keep = largest_cluster_indices(&raw, cfg.cluster_radius_voxels * cfg.voxel_m)?;
    let mut cloud = raw.select(&keep);
    let mut support: Vec<f32> = keep.iter().map(|&i| support[i]).collect();
    if cfg.outlier_neighbors > 0 && cloud.len() > cfg.outlier_neighbors * 2 {
        let keep = statistical_outlier_indices(&cloud, cfg.outlier_neighbors, cfg.outlier_std_ratio)?;
        cloud = cloud.select(&keep);
        support = keep.iter().map(|&i| support[i]).collect();
    }
    let removed = before - cloud.len();
    Ok(Lifted { cloud, support, view_points, removed })
}
