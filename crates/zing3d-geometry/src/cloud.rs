//! Coloured point clouds.

use nalgebra::Point3;

use crate::pose::Pose;

/// A point cloud with optional per-point colour.
///
/// Invariant: `colors` is either empty (no colour) or exactly as long as `points`.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct PointCloud {
    /// Points, metres, in the frame the owner names (usually the world).
    pub points: Vec<Point3<f32>>,
    /// sRGB colours, one per point, or empty.
    pub colors: Vec<[u8; 3]>,
}

impl PointCloud {
    /// An empty cloud.
    pub fn new() -> Self {
        Self::default()
    }

    /// A cloud without colour.
    pub fn from_points(points: Vec<Point3<f32>>) -> Self {
        Self { points, colors: Vec::new() }
    }

    /// An empty cloud with room for `n` points (and colours, if `with_colors`).
    pub fn with_capacity(n: usize, with_colors: bool) -> Self {
        Self {
            points: Vec::with_capacity(n),
            colors: if with_colors { Vec::with_capacity(n) } else { Vec::new() },
        }
    }

    /// Number of points.
    pub fn len(&self) -> usize {
        self.points.len()
    }

    /// Whether the cloud has no points.
    pub fn is_empty(&self) -> bool {
        self.points.is_empty()
    }

    /// Whether the cloud carries colours.
    pub fn has_colors(&self) -> bool {
        !self.colors.is_empty() && self.colors.len() == self.points.len()
    }

    /// Appends another cloud; colour is kept only if both clouds have it (or this one is empty).
    pub fn extend(&mut self, other: &PointCloud) {
        let keep_colors = (self.is_empty() || self.has_colors()) && other.has_colors();
        self.points.extend_from_slice(&other.points);
        if keep_colors {
            self.colors.extend_from_slice(&other.colors);
        } else {
            self.colors.clear();
        }
    }

    /// The points (and colours) at `indices`, in that order.
    pub fn select(&self, indices: &[usize]) -> PointCloud {
        let points = indices.iter().map(|&i| self.points[i]).collect();
        let colors =
            if self.has_colors() { indices.iter().map(|&i| self.colors[i]).collect() } else { Vec::new() };
        PointCloud { points, colors }
    }

    /// The cloud moved by `b_from_a` (this cloud is in frame `a`).
    pub fn transformed(&self, b_from_a: &Pose) -> PointCloud {
        let m = b_from_a.to_homogeneous().cast::<f32>();
        let points = self
            .points
            .iter()
            .map(|p| {
                Point3::new(
                    m[(0, 0)] * p.x + m[(0, 1)] * p.y + m[(0, 2)] * p.z + m[(0, 3)],
                    m[(1, 0)] * p.x + m[(1, 1)] * p.y + m[(1, 2)] * p.z + m[(1, 3)],
                    m[(2, 0)] * p.x + m[(2, 1)] * p.y + m[(2, 2)] * p.z + m[(2, 3)],
                )
            })
            .collect();
        PointCloud { points, colors: self.colors.clone() }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{Translation3, UnitQuaternion};

    #[test]
    fn transform_and_select() {
        let c = PointCloud {
            points: vec![Point3::new(1.0, 0.0, 0.0), Point3::new(0.0, 2.0, 0.0)],
            colors: vec![[1, 2, 3], [4, 5, 6]],
        };
        let pose = Pose::from_parts(
            Translation3::new(0.0, 0.0, 1.0),
            UnitQuaternion::from_euler_angles(0.0, 0.0, std::f64::consts::FRAC_PI_2),
        );
        let t = c.transformed(&pose);
        assert!((t.points[0] - Point3::new(0.0, 1.0, 1.0)).norm() < 1e-6);
        assert_eq!(t.select(&[1]).colors, vec![[4, 5, 6]]);
        let mut a = PointCloud::from_points(vec![Point3::origin()]);
        a.extend(&c);
        assert_eq!(a.len(), 3);
        assert!(!a.has_colors());
    }
}
