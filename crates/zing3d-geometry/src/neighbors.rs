//! A static 3-D k-d tree for nearest-neighbour and radius queries over point clouds.
//!
//! Built once per cloud in `O(n log n)` (median splits along the widest axis), queried in `O(log n)` on
//! average. It holds indices into the caller's point slice, so it never copies colours or payloads.

use nalgebra::Point3;

use crate::boxes::Aabb;
use crate::cloud::PointCloud;

const LEAF_SIZE: usize = 16;

#[derive(Debug, Clone)]
enum Node {
    Leaf { start: usize, end: usize },
    Split { axis: usize, value: f32, left: usize, right: usize },
}

/// A k-d tree over a borrowed slice of points.
#[derive(Debug, Clone)]
pub struct KdTree<'a> {
    points: &'a [Point3<f32>],
    order: Vec<usize>,
    nodes: Vec<Node>,
}

/// A neighbour found by a query: index into the tree's points and squared distance (m^2).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Neighbor {
    /// Index of the point in the slice the tree was built on.
    pub index: usize,
    /// Squared Euclidean distance to the query, square metres.
    pub distance_sq: f32,
}

impl<'a> KdTree<'a> {
    /// Builds a tree over `points`; non-finite points are never returned by queries.
    pub fn new(points: &'a [Point3<f32>]) -> Self {
        let mut order: Vec<usize> =
            (0..points.len()).filter(|&i| points[i].iter().all(|v| v.is_finite())).collect();
        let mut nodes = Vec::with_capacity(2 * order.len() / LEAF_SIZE + 1);
        let n = order.len();
        if n > 0 {
            build(points, &mut order, 0, n, &mut nodes);
        }
        Self { points, order, nodes }
    }

    /// Number of indexed (finite) points.
    pub fn len(&self) -> usize {
        self.order.len()
    }

    /// Whether no point is indexed.
    pub fn is_empty(&self) -> bool {
        self.order.is_empty()
    }

    /// The `k` nearest neighbours of `query`, closest first (fewer if the tree is smaller).
    pub fn nearest(&self, query: &Point3<f32>, k: usize) -> Vec<Neighbor> {
        let mut best: Vec<Neighbor> = Vec::with_capacity(k + 1);
        self.nearest_into(query, k, &mut best);
        best
    }

    /// [`Self::nearest`] into a caller's buffer (cleared first), so loops allocate once.
    pub fn nearest_into(&self, query: &Point3<f32>, k: usize, best: &mut Vec<Neighbor>) {
        best.clear();
        if k == 0 || self.nodes.is_empty() {
            return;
        }
        self.nearest_rec(0, query, k, best);
    }

    /// The nearest neighbour of `query`, if the tree has points.
    pub fn nearest_one(&self, query: &Point3<f32>) -> Option<Neighbor> {
        if self.nodes.is_empty() {
            return None;
        }
        let mut best = Neighbor { index: usize::MAX, distance_sq: f32::INFINITY };
        self.nearest_one_rec(0, query, &mut best);
        (best.index != usize::MAX).then_some(best)
    }

    fn nearest_one_rec(&self, node: usize, q: &Point3<f32>, best: &mut Neighbor) {
        match self.nodes[node] {
            Node::Leaf { start, end } => {
                for &i in &self.order[start..end] {
                    let d = (self.points[i] - q).norm_squared();
                    if d < best.distance_sq {
                        *best = Neighbor { index: i, distance_sq: d };
                    }
                }
            }
            Node::Split { axis, value, left, right } => {
                let diff = q[axis] - value;
                let (near, far) = if diff < 0.0 { (left, right) } else { (right, left) };
                self.nearest_one_rec(near, q, best);
                if diff * diff < best.distance_sq {
                    self.nearest_one_rec(far, q, best);
                }
            }
        }
    }

    fn nearest_rec(&self, node: usize, q: &Point3<f32>, k: usize, best: &mut Vec<Neighbor>) {
        match self.nodes[node] {
            Node::Leaf { start, end } => {
                for &i in &self.order[start..end] {
                    let d = (self.points[i] - q).norm_squared();
                    if best.len() < k || d < best[best.len() - 1].distance_sq {
                        let pos = best.partition_point(|n| n.distance_sq <= d);
                        best.insert(pos, Neighbor { index: i, distance_sq: d });
                        best.truncate(k);
                    }
                }
            }
            Node::Split { axis, value, left, right } => {
                let diff = q[axis] - value;
                let (near, far) = if diff < 0.0 { (left, right) } else { (right, left) };
                self.nearest_rec(near, q, k, best);
                if best.len() < k || diff * diff < best[best.len() - 1].distance_sq {
                    self.nearest_rec(far, q, k, best);
                }
            }
        }
    }

    /// Every point within `radius_m` of `query` (unordered).
    pub fn within_radius(&self, query: &Point3<f32>, radius_m: f32, out: &mut Vec<Neighbor>) {
        out.clear();
        if !self.nodes.is_empty() {
            self.radius_rec(0, query, radius_m * radius_m, out);
        }
    }

    fn radius_rec(&self, node: usize, q: &Point3<f32>, r2: f32, out: &mut Vec<Neighbor>) {
        match self.nodes[node] {
            Node::Leaf { start, end } => {
                for &i in &self.order[start..end] {
                    let d = (self.points[i] - q).norm_squared();
                    if d <= r2 {
                        out.push(Neighbor { index: i, distance_sq: d });
                    }
                }
            }
            Node::Split { axis, value, left, right } => {
                let diff = q[axis] - value;
                if diff < 0.0 || diff * diff <= r2 {
                    self.radius_rec(left, q, r2, out);
                }
                if diff >= 0.0 || diff * diff <= r2 {
                    self.radius_rec(right, q, r2, out);
                }
            }
        }
    }
}

fn build(
    points: &[Point3<f32>],
    order: &mut [usize],
    start: usize,
    end: usize,
    nodes: &mut Vec<Node>,
) -> usize {
    let id = nodes.len();
    if end - start <= LEAF_SIZE {
        nodes.push(Node::Leaf { start, end });
        return id;
    }
    let slice = &mut order[start..end];
    let (mut lo, mut hi) = ([f32::INFINITY; 3], [f32::NEG_INFINITY; 3]);
    for &i in slice.iter() {
        for a in 0..3 {
            lo[a] = lo[a].min(points[i][a]);
            hi[a] = hi[a].max(points[i][a]);
        }
    }
    let axis = (0..3).max_by(|&a, &b| (hi[a] - lo[a]).total_cmp(&(hi[b] - lo[b]))).unwrap_or(0);
    if hi[axis] - lo[axis] <= 0.0 {
        // All points coincide: splitting cannot separate them.
        nodes.push(Node::Leaf { start, end });
        return id;
    }
    let mid = slice.len() / 2;
    slice.select_nth_unstable_by(mid, |&a, &b| points[a][axis].total_cmp(&points[b][axis]));
    let value = points[slice[mid]][axis];
    nodes.push(Node::Leaf { start: 0, end: 0 }); // placeholder, replaced below
    let left = build(points, order, start, start + mid, nodes);
    let right = build(points, order, start + mid, end, nodes);
    nodes[id] = Node::Split { axis, value, left, right };
    id
}

/// The distance between the closest pair of points of two clouds, exact: a k-d tree over the larger
/// cloud, queried with the smaller one's points, skipping points farther from the larger cloud's box
/// than the best distance so far. `None` when either cloud has no points (or no finite pair).
pub fn closest_points_distance(a: &PointCloud, b: &PointCloud) -> Option<f64> {
    if a.is_empty() || b.is_empty() {
        return None;
    }
    let (big, small) = if a.len() >= b.len() { (a, b) } else { (b, a) };
    let tree = KdTree::new(&big.points);
    let bounds = Aabb::from_points(&big.points)?;
    let mut best = f32::INFINITY;
    for p in &small.points {
        let to_box = bounds.distance_to_point(&p.cast::<f64>()) as f32;
        if to_box * to_box >= best {
            continue;
        }
        if let Some(n) = tree.nearest_one(p) {
            best = best.min(n.distance_sq);
        }
        if best == 0.0 {
            break;
        }
    }
    best.is_finite().then(|| f64::from(best).sqrt())
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    proptest! {
        #[test]
        fn matches_brute_force(pts in proptest::collection::vec((-3.0f32..3.0, -3.0f32..3.0, -3.0f32..3.0), 1..200),
                               q in (-3.0f32..3.0, -3.0f32..3.0, -3.0f32..3.0), k in 1usize..10, r in 0.1f32..2.0) {
            let points: Vec<Point3<f32>> = pts.iter().map(|&(x, y, z)| Point3::new(x, y, z)).collect();
            let query = Point3::new(q.0, q.1, q.2);
            let tree = KdTree::new(&points);
            let mut brute: Vec<f32> = points.iter().map(|p| (p - query).norm_squared()).collect();
            brute.sort_by(f32::total_cmp);
            let got: Vec<f32> = tree.nearest(&query, k).iter().map(|n| n.distance_sq).collect();
            prop_assert_eq!(&got[..], &brute[..k.min(brute.len())]);
            prop_assert_eq!(tree.nearest_one(&query).map(|n| n.distance_sq), brute.first().copied());
            let mut within = Vec::new();
            tree.within_radius(&query, r, &mut within);
            prop_assert_eq!(within.len(), brute.iter().filter(|&&d| d <= r * r).count());
        }
    }

    #[test]
    fn many_identical_points_and_nan() {
        let mut points = vec![Point3::new(1.0f32, 1.0, 1.0); 100];
        points.push(Point3::new(f32::NAN, 0.0, 0.0));
        points.push(Point3::new(0.0, 0.0, 0.0));
        let tree = KdTree::new(&points);
        assert_eq!(tree.len(), 101);
        assert_eq!(tree.nearest(&Point3::origin(), 1)[0].index, 101);
        assert_eq!(tree.nearest(&Point3::new(1.0, 1.0, 1.0), 5).len(), 5);
    }
}
