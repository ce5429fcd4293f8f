//! Centroids: the plain mean and a robust one.
//!
//! The mean of an object's masked points is dragged by mask bleed (background pixels at depth edges land
//! on the wall behind). The robust centroid is the geometric median (the point minimising the sum of
//! Euclidean distances), which tolerates up to half the points being outliers; it is computed with
//! Weiszfeld's algorithm (Weiszfeld 1937; Vardi & Zhang 2000 for the fix at data points), starting from the
//! coordinate-wise median.

use nalgebra::{Point3, Vector3};

/// Iterations of Weiszfeld's algorithm at most.
const MAX_WEISZFELD_ITERATIONS: usize = 64;
/// Stop when an iteration moves the estimate less than this, metres.
const WEISZFELD_TOLERANCE_M: f64 = 1e-5;

/// Arithmetic mean of the finite points; `None` if there are none.
pub fn mean_centroid(points: &[Point3<f32>]) -> Option<Point3<f64>> {
    let mut sum = Vector3::zeros();
    let mut n = 0usize;
    for p in points.iter().filter(|p| p.iter().all(|v| v.is_finite())) {
        sum += p.coords.cast::<f64>();
        n += 1;
    }
    (n > 0).then(|| Point3::from(sum / n as f64))
}

/// Coordinate-wise median of the finite points; `None` if there are none.
pub fn coordinate_median(points: &[Point3<f32>]) -> Option<Point3<f64>> {
    let finite: Vec<&Point3<f32>> = points.iter().filter(|p| p.iter().all(|v| v.is_finite())).collect();
    if finite.is_empty() {
        return None;
    }
    let mut out = Point3::origin();
    let mut axis_values: Vec<f32> = Vec::with_capacity(finite.len());
    for a in 0..3 {
        axis_values.clear();
        axis_values.extend(finite.iter().map(|p| p[a]));
        let mid = axis_values.len() / 2;
        let (_, m, _) = axis_values.select_nth_unstable_by(mid, f32::total_cmp);
        out[a] = f64::from(*m);
    }
    Some(out)
}

/// Robust centroid: the geometric median of the finite points; `None` if there are none.
///
/// ```
/// use nalgebra::Point3;
/// use zing3d_geometry::{robust_centroid, mean_centroid};
/// let mut pts = vec![Point3::new(0.0f32, 0.0, 1.0); 80];
/// pts.extend(vec![Point3::new(0.0f32, 0.0, 3.0); 20]); // bleed onto a wall 2 m behind
/// assert!((robust_centroid(&pts).unwrap().z - 1.0).abs() < 0.01);
/// assert!((mean_centroid(&pts).unwrap().z - 1.4).abs() < 0.01);
/// ```
pub fn robust_centroid(points: &[Point3<f32>]) -> Option<Point3<f64>> {
    weighted_robust_centroid(points, &[])
}

/// Weighted geometric median: minimises `sum_i w_i |x_i - y|`. `weights` must be empty (all 1) or one
/// non-negative weight per point; points with zero or non-finite weight are ignored. Voxel clouds pass
/// their points-per-voxel counts, so a surface seen in many pixels counts more than a voxel of bleed.
pub fn weighted_robust_centroid(points: &[Point3<f32>], weights: &[f32]) -> Option<Point3<f64>> {
    let weight =
        |i: usize| if weights.is_empty() { 1.0 } else { f64::from(weights.get(i).copied().unwrap_or(0.0)) };
    let data: Vec<(Vector3<f64>, f64)> = points
        .iter()
        .enumerate()
        .filter(|(i, p)| p.iter().all(|v| v.is_finite()) && weight(*i).is_finite() && weight(*i) > 0.0)
        .map(|(i, p)| (p.coords.cast::<f64>(), weight(i)))
        .collect();
    if data.is_empty() {
        return None;
    }
    // Start from the weighted mean (the coordinate-wise median for unit weights).
    let mut y = if weights.is_empty() {
        coordinate_median(points)?
    } else {
        let total: f64 = data.iter().map(|(_, w)| w).sum();
        Point3::from(data.iter().map(|(x, w)| x * *w).sum::<Vector3<f64>>() / total)
    };
    for _ in 0..MAX_WEISZFELD_ITERATIONS {
        let mut num = Vector3::zeros();
        let mut den = 0.0;
        let mut coincident = 0.0;
        let mut pull = Vector3::zeros();
        for (x, w) in &data {
            let diff = x - y.coords;
            let d = diff.norm();
            if d < 1e-12 {
                coincident += w;
                continue;
            }
            num += x * (w / d);
            den += w / d;
            pull += diff * (w / d);
        }
        if den == 0.0 {
            break; // every point sits on the estimate
        }
        let t = num / den;
        // Vardi-Zhang step: when the estimate sits on data points, move only if the pull exceeds them.
        let next = if coincident > 0.0 {
            let r = pull.norm();
            if r <= coincident {
                break;
            }
            let w = (1.0 - coincident / r).max(0.0);
            w * t + (1.0 - w) * y.coords
        } else {
            t
        };
        let step = (next - y.coords).norm();
        y = Point3::from(next);
        if step < WEISZFELD_TOLERANCE_M {
            break;
        }
    }
    Some(y)
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    #[test]
    fn empty_and_nan() {
        assert!(mean_centroid(&[]).is_none());
        assert!(robust_centroid(&[Point3::new(f32::NAN, 0.0, 0.0)]).is_none());
        let c = robust_centroid(&[Point3::new(1.0, 2.0, 3.0)]).unwrap();
        assert_eq!(c, Point3::new(1.0, 2.0, 3.0));
    }

    #[test]
    fn geometric_median_of_square_is_centre() {
        let pts = [
            Point3::new(0.0f32, 0.0, 0.0),
            Point3::new(2.0, 0.0, 0.0),
            Point3::new(0.0, 2.0, 0.0),
            Point3::new(2.0, 2.0, 0.0),
        ];
        let c = robust_centroid(&pts).unwrap();
        assert!((c - Point3::new(1.0, 1.0, 0.0)).norm() < 1e-4);
    }

    #[test]
    fn weights_pull_the_median() {
        let pts = [Point3::new(0.0f32, 0.0, 0.0), Point3::new(1.0, 0.0, 0.0)];
        let c = weighted_robust_centroid(&pts, &[9.0, 1.0]).unwrap();
        assert!(c.x < 0.01, "{c:?}");
        assert!(weighted_robust_centroid(&pts, &[0.0, 0.0]).is_none());
        let u = weighted_robust_centroid(&pts, &[1.0, 1.0]).unwrap();
        assert!((0.0..=1.0).contains(&u.x));
    }

    proptest! {
        #[test]
        fn robust_centroid_resists_a_minority_of_outliers(cx in -5.0f32..5.0, n_out in 0usize..40) {
            let mut pts: Vec<Point3<f32>> = (0..60).map(|i| Point3::new(cx + (i % 5) as f32 * 0.01, (i / 5 % 4) as f32 * 0.01, 1.0)).collect();
            pts.extend((0..n_out).map(|i| Point3::new(cx + 3.0, 0.0, 4.0 + i as f32 * 0.1)));
            let c = robust_centroid(&pts).unwrap();
            prop_assert!((c.x - f64::from(cx) - 0.02).abs() < 0.1, "{c:?}");
            prop_assert!((c.z - 1.0).abs() < 0.1);
        }
    }
}

/// Trimmed mean: the mean of the points nearest the geometric median, leaving out the `trim` share
/// farthest from it (0.1: the farthest tenth). Unlike the median it is not pulled towards the densest
/// part of an elongated or one-sided surface (a table top seen with its legs, a counter seen at one
/// end), while what bleed sits in the tail is dropped.
pub fn trimmed_mean_centroid(points: &[Point3<f32>], trim: f64) -> Option<Point3<f64>> {
    let median = robust_centroid(points)?;
    let mut d: Vec<(f64, Vector3<f64>)> = points
        .iter()
        .filter(|p| p.iter().all(|v| v.is_finite()))
        .map(|p| {
            let x = p.coords.cast::<f64>();
            ((x - median.coords).norm(), x)
        })
        .collect();
    d.sort_by(|a, b| a.0.total_cmp(&b.0));
    let keep = ((d.len() as f64 * (1.0 - trim.clamp(0.0, 0.9))).ceil() as usize).clamp(1, d.len());
    let sum: Vector3<f64> = d[..keep].iter().map(|(_, x)| *x).sum();
    Some(Point3::from(sum / keep as f64))
}

#[cfg(test)]
mod trimmed_tests {
    use super::*;

    #[test]
    fn trimmed_mean_follows_the_shape_and_drops_the_tail() {
        // A 1 m bar sampled densely at one end: the median sits in the dense end, the mean in the middle.
        let mut pts: Vec<Point3<f32>> = (0..100).map(|i| Point3::new(i as f32 * 0.01, 0.0, 0.0)).collect();
        pts.extend((0..100).map(|i| Point3::new(i as f32 * 0.001, 0.0, 0.0)));
        // And 5 % bleed 3 m away.
        pts.extend((0..10).map(|_| Point3::new(0.5, 3.0, 0.0)));
        let t = trimmed_mean_centroid(&pts, 0.1).unwrap();
        assert!(t.y.abs() < 1e-9, "bleed kept: {t}");
        let m = robust_centroid(&pts).unwrap();
        assert!(t.x > m.x, "{t} {m}");
        assert!(trimmed_mean_centroid(&[], 0.1).is_none());
    }
}
