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
    major_cluster_indices, statistical_outlier_indices,
};

use std::collections::BTreeSet;

use zing3d_geometry::WorldUp;
use zing3d_geometry::nalgebra::Point3;
use zing3d_graph::{ObjectNode, Observation};
use zing3d_scene2d::ChunkObject;

use crate::association::ObjectUncertainty;
use crate::config::MappingConfig;
use crate::error::Result;
use crate::grounding::Grounding;
use crate::multiview::ObjectViews;
use crate::report::CentroidEvidence;
use crate::structure::Structure;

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
    /// Clusters kept: those with at least this share of the largest one's points. At 1 only the
    /// largest (mask bleed onto things apart from the object is dropped); the segment vote uses
    /// [`crate::SegmentConfig::part_share`] instead, as an object's parts may stand apart.
    pub cluster_keep_share: f32,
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
            cluster_keep_share: 1.0,
            outlier_neighbors: 8,
            outlier_std_ratio: 2.0,
            min_points: 30,
        }
    }
}

impl LiftConfig {
    /// Checks ranges: the voxel and cluster radius positive, `0 <= min_depth_m < max_depth_m`, the
    /// outlier ratio not negative, `min_points` at least 1 (`outlier_neighbors` is any count, 0 off).
    ///
    /// # Errors
    /// The first value out of range, named by its path in the settings file.
    pub fn validate(&self) -> Result<(), String> {
        use crate::config::{above, at_least, non_negative, positive, share};
        positive("lift.voxel_m", self.voxel_m)?;
        non_negative("lift.min_depth_m", self.min_depth_m)?;
        positive("lift.max_depth_m", self.max_depth_m)?;
        above("lift.max_depth_m", self.max_depth_m, "lift.min_depth_m", self.min_depth_m)?;
        positive("lift.cluster_radius_voxels", self.cluster_radius_voxels)?;
        share("lift.cluster_keep_share", self.cluster_keep_share)?;
        non_negative("lift.outlier_std_ratio", self.outlier_std_ratio)?;
        at_least("lift.min_points", self.min_points, 1)?;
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
/// cluster (and those near its size, [`LiftConfig::cluster_keep_share`]), then drops statistical
/// outliers.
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
    let keep = major_cluster_indices(&raw, cfg.cluster_radius_voxels * cfg.voxel_m, cfg.cluster_keep_share)?;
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

/// The lift step of the engine: a grounded chunk object becomes a graph node with its centroid
/// evidence and position uncertainty.
pub(crate) struct ObjectLifter<'a> {
    /// The engine's settings.
    pub config: &'a MappingConfig,
    /// The structural-surface model (points on it are dropped).
    pub structure: &'a Structure,
    /// The world's up axis.
    pub up: WorldUp,
    /// The grounding was the segment vote: the views' boxes have decided what is the object, so no
    /// carving, clusters kept down to [`crate::SegmentConfig::part_share`] of the largest (an
    /// object's parts may stand apart), and segments hold no stray points for the outlier pass.
    pub voted: bool,
    /// The visit its sightings belong to.
    pub visit: u32,
}

/// A chunk object lifted to 3D, ready to associate.
pub(crate) struct LiftedObject {
    /// The object as a graph node (not yet inserted).
    pub node: ObjectNode,
    /// Its chunk centroid as evidence.
    pub evidence: Option<CentroidEvidence>,
    /// How well this observation places it.
    pub uncertainty: ObjectUncertainty,
    /// Voxels dropped as floor, ceiling, wall or support surface.
    pub structural: usize,
    /// Voxels carved by the other views.
    pub carved: usize,
}

impl ObjectLifter<'_> {
    /// Lifts the grounded views: back-projection into one voxel grid, structural points dropped,
    /// points the other views see outside the boxes carved, the largest cluster kept. `None` (with a
    /// warning) when too little is left.
    pub(crate) fn lift(
        &self,
        object: &ChunkObject,
        ci: usize,
        frames: &[Frame],
        groundings: &[(usize, Grounding)],
        views: &ObjectViews<'_>,
        warnings: &mut Vec<String>,
    ) -> Result<Option<LiftedObject>> {
        let cfg = self.config;
        let lifted_views: Vec<LiftedView<'_>> =
            groundings.iter().map(|(i, g)| LiftedView { frame: &frames[*i], grounding: g }).collect();
        let raw = integrate(&lifted_views, &cfg.lift, cfg.depth_layer.pixel_stride)?;
        let (mut keep, _) = self.structure.keep_indices(&raw.cloud.points);
        let kept: Vec<Point3<f32>> = keep.iter().map(|&i| raw.cloud.points[i]).collect();
        let support = self.structure.support_surface_indices(&kept);
        if !support.is_empty() {
            let drop: BTreeSet<usize> = support.into_iter().collect();
            keep = keep.into_iter().enumerate().filter(|(k, _)| !drop.contains(k)).map(|(_, i)| i).collect();
        }
        let structural = raw.cloud.len() - keep.len();
        let cloud = raw.cloud.select(&keep);
        let counts: Vec<u32> = keep.iter().map(|&i| raw.counts[i]).collect();
        let (keep, quality) = if !self.voted {
            views.carve(&cloud.points)
        } else {
            ((0..cloud.len()).collect(), vec![1.0; cloud.len()])
        };
        let carved = cloud.len() - keep.len();
        let support: Vec<f32> = keep.iter().zip(&quality).map(|(&i, &q)| counts[i] as f32 * q).collect();
        let lift = if self.voted {
            LiftConfig { outlier_neighbors: 0, cluster_keep_share: cfg.segments.part_share, ..cfg.lift }
        } else {
            cfg.lift
        };
        let lifted: Lifted = clean(cloud.select(&keep), support, raw.view_points, &lift)?;
        if lifted.cloud.len() < cfg.lift.min_points {
            warnings.push(format!(
                "chunk {ci} object {} ({}): {} points after cleaning, fewer than {}: dropped",
                object.id,
                object.label,
                lifted.cloud.len(),
                cfg.lift.min_points
            ));
            return Ok(None);
        }
        let evidence =
            zing3d_geometry::weighted_robust_centroid(&lifted.cloud.points, &lifted.support).map(|c| {
                let w: f64 = lifted.support.iter().map(|&s| f64::from(s)).sum();
                CentroidEvidence { weight: w, weighted_sum: [c.x * w, c.y * w, c.z * w] }
            });
        let mean_depth = groundings.iter().map(|(_, g)| f64::from(g.seed_depth_m)).sum::<f64>()
            / groundings.len().max(1) as f64;
        let uncertainty = ObjectUncertainty::of_observation(
            &cfg.association,
            mean_depth,
            groundings.len(),
            views.border_cut_share(),
        );
        let up = self.up;
        let Some(mut node) = ObjectNode::from_cloud(&object.label, lifted.cloud, up) else {
            warnings.push(format!("chunk {ci} object {}: no finite points", object.id));
            return Ok(None);
        };
        node.category = object.category.clone();
        node.descriptions.push(object.description.clone());
        node.sources.insert(zing3d_graph::ChunkSource { chunk: ci as u32, chunk_object: object.id });

        for ((i, g), n) in groundings.iter().zip(&lifted.view_points) {
            let b = object.views.iter().find(|v| v.frame == *i).map(|v| v.box_px);
            node.observations.push(Observation {
                chunk: ci as u32,
                frame_index: frames[*i].index as u32,
                frame_name: frames[*i].name.clone(),
                bbox_px: b
                    .map_or([0.0; 4], |b| [b.x_min as f32, b.y_min as f32, b.x_max as f32, b.y_max as f32]),
                mask_pixels: g.pixels as u32,
                num_points: *n as u32,
            });
            node.note_seen(zing3d_graph::Sighting {
                visit: self.visit,
                frame_index: frames[*i].index as u32,
                timestamp_s: frames[*i].timestamp_s.filter(|t| t.is_finite()),
            });
        }
        node.confidence = node.evidence_confidence();
        Ok(Some(LiftedObject { node, evidence, uncertainty, structural, carved }))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn lift_settings_out_of_range_are_refused_by_their_path() {
        let e = LiftConfig { max_depth_m: 0.05, ..Default::default() }.validate().unwrap_err();
        assert_eq!(e, "lift.max_depth_m must be > lift.min_depth_m (0.1), got 0.05");
        crate::config::assert_refuses(
            LiftConfig::validate,
            &[
                ("lift.voxel_m", &|c| c.voxel_m = f32::NAN),
                ("lift.voxel_m", &|c| c.voxel_m = 0.0),
                ("lift.min_depth_m", &|c| c.min_depth_m = -0.1),
                ("lift.cluster_radius_voxels", &|c| c.cluster_radius_voxels = -1.0),
                ("lift.outlier_std_ratio", &|c| c.outlier_std_ratio = f32::NAN),
                ("lift.min_points", &|c| c.min_points = 0),
            ],
        );
        // No outlier removal is a setting, not an error.
        LiftConfig { outlier_neighbors: 0, ..Default::default() }.validate().unwrap();
    }
}
