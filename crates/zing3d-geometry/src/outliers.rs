//! Outlier removal for object clouds.
//!
//! - [`statistical_outlier_indices`]: keeps points whose mean distance to their `k` nearest neighbours is
//!   at most `mean + std_ratio * std` over the cloud (PCL's `StatisticalOutlierRemoval`, Rusu et al. 2008).
//! - [`largest_cluster_indices`]: Euclidean clustering (points closer than `radius_m` are connected) and
//!   keeps the largest component: the usual cure for mask bleed onto a background surface.

use rayon::prelude::*;

use crate::cloud::PointCloud;
use crate::error::{GeometryError, Result};
use crate::neighbors::KdTree;

/// Indices of the points kept by statistical outlier removal, in input order.
pub fn statistical_outlier_indices(cloud: &PointCloud, k: usize, std_ratio: f32) -> Result<Vec<usize>> {
    if k == 0 || !(std_ratio.is_finite() && std_ratio >= 0.0) {
        return Err(GeometryError::InvalidParameter(format!("k = {k}, std_ratio = {std_ratio}")));
    }
    let n = cloud.len();
    if n <= k {
        return Ok((0..n).collect());
    }
    let tree = KdTree::new(&cloud.points);
    let mean_dist: Vec<f32> = cloud
        .points
        .par_iter()
        .map_init(
            || Vec::with_capacity(k + 2),
            |nn, p| {
                if !p.iter().all(|v| v.is_finite()) {
                    return f32::INFINITY;
                }
                // k + 1 because the point finds itself first.
                tree.nearest_into(p, k + 1, nn);
                nn.iter().skip(1).map(|n| n.distance_sq.sqrt()).sum::<f32>() / k as f32
            },
        )
        .collect();
    let finite: Vec<f64> = mean_dist.iter().filter(|d| d.is_finite()).map(|&d| f64::from(d)).collect();
    if finite.is_empty() {
        return Ok(Vec::new());
    }
    let mean = finite.iter().sum::<f64>() / finite.len() as f64;
    let var = finite.iter().map(|d| (d - mean).powi(2)).sum::<f64>() / finite.len() as f64;
    let threshold = mean + f64::from(std_ratio) * var.sqrt();
    Ok((0..n).filter(|&i| f64::from(mean_dist[i]) <= threshold).collect())
}

/// Indices of the largest Euclidean cluster (points within `radius_m` are linked), in input order.
pub fn largest_cluster_indices(cloud: &PointCloud, radius_m: f32) -> Result<Vec<usize>> {
    let labels = euclidean_clusters(cloud, radius_m)?;
    let sizes = cluster_sizes(&labels);
    let Some(best) = (0..sizes.len()).max_by_key(|&l| (sizes[l], std::cmp::Reverse(l))) else {
        return Ok(Vec::new());
    };
    Ok((0..cloud.len()).filter(|&i| labels[i] == Some(best)).collect())
}

/// Indices of the Euclidean clusters (points within `radius_m` are linked) holding at least
/// `min_share` of the largest one's points, in input order: the largest alone at 1.
pub fn major_cluster_indices(cloud: &PointCloud, radius_m: f32, min_share: f32) -> Result<Vec<usize>> {
    let labels = euclidean_clusters(cloud, radius_m)?;
    let sizes = cluster_sizes(&labels);
    let Some(&largest) = sizes.iter().max() else {
        return Ok(Vec::new());
    };
    let least = (f64::from(min_share.clamp(0.0, 1.0)) * largest as f64).ceil().max(1.0) as usize;
    Ok((0..cloud.len()).filter(|&i| labels[i].is_some_and(|l| sizes[l] >= least)).collect())
}

/// Points per cluster label.
fn cluster_sizes(labels: &[Option<usize>]) -> Vec<usize> {
    let mut sizes: Vec<usize> = Vec::new();
    for &l in labels.iter().flatten() {
        if l >= sizes.len() {
            sizes.resize(l + 1, 0);
        }
        sizes[l] += 1;
    }
    sizes
}

/// Cluster label per point (`None` for non-finite points); labels are numbered in order of first point.
pub fn euclidean_clusters(cloud: &PointCloud, radius_m: f32) -> Result<Vec<Option<usize>>> {
    if !(radius_m.is_finite() && radius_m > 0.0) {
        return Err(GeometryError::InvalidParameter(format!("cluster radius {radius_m} m must be positive")));
    }
    let tree = KdTree::new(&cloud.points);
    let n = cloud.len();
    let mut labels: Vec<Option<usize>> = vec![None; n];
    let mut next = 0usize;
    let mut stack = Vec::new();
    let mut found = Vec::new();
    for seed in 0..n {
        if labels[seed].is_some() || !cloud.points[seed].iter().all(|v| v.is_finite()) {
            continue;
        }
        labels[seed] = Some(next);
        stack.push(seed);
        while let Some(i) = stack.pop() {
            tree.within_radius(&cloud.points[i], radius_m, &mut found);
            for nb in &found {
                if labels[nb.index].is_none() {
                    labels[nb.index] = Some(next);
                    stack.push(nb.index);
                }
            }
        }
        next += 1;
    }
    Ok(labels)
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Point3;

    fn blob(cx: f32, n: usize) -> Vec<Point3<f32>> {
        (0..n).map(|i| Point3::new(cx + (i % 10) as f32 * 0.01, (i / 10) as f32 * 0.01, 0.0)).collect()
    }

    #[test]
    fn major_clusters_keep_the_parts_near_the_largest_size_and_drop_crumbs() {
        // A pot of 27 points, its leaves of 12 apart above it, and a crumb of 2 farther off.
        let mut points = Vec::new();
        for i in 0..3 {
            for j in 0..3 {
                for k in 0..3 {
                    points.push(Point3::new(i as f32 * 0.02, j as f32 * 0.02, k as f32 * 0.02));
                }
            }
        }
        for i in 0..12 {
            points.push(Point3::new(i as f32 * 0.02, 0.0, 0.5));
        }
        points.push(Point3::new(2.0, 0.0, 0.0));
        points.push(Point3::new(2.02, 0.0, 0.0));
        let cloud = PointCloud::from_points(points);
        assert_eq!(major_cluster_indices(&cloud, 0.05, 1.0).unwrap().len(), 27);
        assert_eq!(major_cluster_indices(&cloud, 0.05, 0.25).unwrap().len(), 39);
        assert_eq!(major_cluster_indices(&cloud, 0.05, 0.0).unwrap().len(), 41);
        assert_eq!(
            largest_cluster_indices(&cloud, 0.05).unwrap(),
            major_cluster_indices(&cloud, 0.05, 1.0).unwrap()
        );
    }

    #[test]
    fn largest_cluster_drops_background_blob() {
        let mut pts = blob(0.0, 100);
        pts.extend(blob(2.0, 30));
        pts.push(Point3::new(f32::NAN, 0.0, 0.0));
        let cloud = PointCloud::from_points(pts);
        let keep = largest_cluster_indices(&cloud, 0.05).unwrap();
        assert_eq!(keep, (0..100).collect::<Vec<_>>());
        let labels = euclidean_clusters(&cloud, 0.05).unwrap();
        assert_eq!(labels[100], Some(1));
        assert_eq!(labels[130], None);
        assert!(largest_cluster_indices(&cloud, 0.0).is_err());
    }

    #[test]
    fn statistical_removes_isolated_points() {
        let mut pts = blob(0.0, 200);
        pts.push(Point3::new(5.0, 5.0, 5.0));
        pts.push(Point3::new(-4.0, 0.0, 1.0));
        let cloud = PointCloud::from_points(pts);
        let keep = statistical_outlier_indices(&cloud, 8, 1.0).unwrap();
        assert!(!keep.contains(&200) && !keep.contains(&201));
        assert!(keep.len() >= 190);
        assert!(statistical_outlier_indices(&cloud, 0, 1.0).is_err());
    }
}
