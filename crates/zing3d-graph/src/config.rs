//! The graph's configuration.

use serde::{Deserialize, Serialize};
use zing3d_geometry::WorldUp;

use crate::error::{GraphError, Result};

/// Settings that bound what an object node stores and how the spatial index is laid out.
///
/// Saved with the graph (see `docs/graph.md`), so a loaded graph behaves like the one that was saved.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct GraphConfig {
    /// The world's up direction; gravity boxes are fitted with it. Default +Z.
    pub world_up: WorldUp,
    /// Voxel side used to downsample every stored object cloud, metres. Default 0.02.
    pub voxel_size_m: f32,
    /// Most points an object's cloud may keep; larger clouds are re-voxelized coarser. Default 4096.
    pub max_points_per_object: usize,
    /// Most distinct descriptions an object keeps (the first ones seen). Default 8.
    pub max_descriptions: usize,
    /// Most observations an object keeps (the latest ones, by chunk then frame). Default 256.
    pub max_observations: usize,
    /// Side of the spatial index's cubic cells, metres. Default 1.0.
    pub spatial_cell_m: f64,
}

impl Default for GraphConfig {
    fn default() -> Self {
        Self {
            world_up: WorldUp::z_up(),
            voxel_size_m: 0.02,
            max_points_per_object: 4096,
            max_descriptions: 8,
            max_observations: 256,
            spatial_cell_m: 1.0,
        }
    }
}

impl GraphConfig {
    /// Checks every field is in range.
    pub fn validate(&self) -> Result<()> {
        if !(self.voxel_size_m.is_finite() && self.voxel_size_m > 0.0) {
            return Err(GraphError::InvalidConfig(format!(
                "voxel_size_m = {} must be positive and finite",
                self.voxel_size_m
            )));
        }
        if self.max_points_per_object == 0 {
            return Err(GraphError::InvalidConfig("max_points_per_object must be at least 1".into()));
        }
        if self.max_observations == 0 {
            return Err(GraphError::InvalidConfig("max_observations must be at least 1".into()));
        }
        if !(self.spatial_cell_m.is_finite() && self.spatial_cell_m > 0.0) {
            return Err(GraphError::InvalidConfig(format!(
                "spatial_cell_m = {} must be positive and finite",
                self.spatial_cell_m
            )));
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn default_is_valid_and_bad_values_are_rejected() {
        GraphConfig::default().validate().expect("default config is valid");
        for bad in [
            GraphConfig { voxel_size_m: 0.0, ..Default::default() },
            GraphConfig { voxel_size_m: f32::NAN, ..Default::default() },
            GraphConfig { max_points_per_object: 0, ..Default::default() },
            GraphConfig { max_observations: 0, ..Default::default() },
            GraphConfig { spatial_cell_m: -1.0, ..Default::default() },
        ] {
            assert!(matches!(bad.validate(), Err(GraphError::InvalidConfig(_))), "{bad:?}");
        }
    }
}
