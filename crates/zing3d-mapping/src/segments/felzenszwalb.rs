//! Graph-based segmentation (Felzenszwalb & Huttenlocher, IJCV 2004) over any weighted graph.
//!
//! Edges are taken in increasing weight; an edge joins its two components when its weight is at most
//! the smaller of their thresholds `Int(C) + k / |C|`, `Int(C)` being the largest edge weight inside
//! `C` (the largest edge of its minimum spanning tree). Small components are then joined to a
//! neighbour along their lightest edges until each has at least `min_size` elements.

/// One undirected edge between elements `a` and `b`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Edge {
    /// Dissimilarity of the two ends, at least 0.
    pub weight: f32,
    /// One end.
    pub a: u32,
    /// The other end.
    pub b: u32,
}

/// Union-find over `n` elements with component sizes and internal differences.
struct Forest {
    parent: Vec<u32>,
    size: Vec<u32>,
    internal: Vec<f32>,
}

impl Forest {
    fn new(n: usize) -> Self {
        Self { parent: (0..n as u32).collect(), size: vec![1; n], internal: vec![0.0; n] }
    }

    fn find(&mut self, x: u32) -> u32 {
        let mut root = x;
        while self.parent[root as usize] != root {
            root = self.parent[root as usize];
        }
        let mut x = x;
        while self.parent[x as usize] != root {
            let next = self.parent[x as usize];
            self.parent[x as usize] = root;
            x = next;
        }
        root
    }

    /// Joins two roots; the merged component's internal difference becomes `weight` (edges come in
    /// increasing weight, so it is the largest so far).
    fn join(&mut self, a: u32, b: u32, weight: f32) {
        let (big, small) = if self.size[a as usize] >= self.size[b as usize] { (a, b) } else { (b, a) };
        self.parent[small as usize] = big;
        self.size[big as usize] += self.size[small as usize];
        self.internal[big as usize] =
            weight.max(self.internal[big as usize]).max(self.internal[small as usize]);
    }
}

/// Segments `n` elements connected by `edges` (sorted here by weight, ties in the given order): returns each element's segment,
/// numbered `0..` in order of each segment's first element. `k` scales the threshold (larger: larger
/// segments); components under `min_size` elements join the neighbour across their lightest edge
/// (an element with no edges stays a segment of its own).
pub(crate) fn segment(n: usize, edges: &mut [Edge], k: f32, min_size: u32) -> Vec<u32> {
    // Weights are not negative, so their bits sort as the weights do; ties keep the given order.
    let mut order: Vec<u64> = edges
        .iter()
        .enumerate()
        .map(|(i, e)| u64::from(e.weight.max(0.0).to_bits()) << 32 | i as u64)
        .collect();
    order.sort_unstable();
    let sorted: Vec<Edge> = order.iter().map(|&k| edges[(k & u64::from(u32::MAX)) as usize]).collect();
    edges.copy_from_slice(&sorted);
    let mut forest = Forest::new(n);
    for e in edges.iter() {
        let (ra, rb) = (forest.find(e.a), forest.find(e.b));
        if ra == rb {
            continue;
        }
        let ta = forest.internal[ra as usize] + k / forest.size[ra as usize] as f32;
        let tb = forest.internal[rb as usize] + k / forest.size[rb as usize] as f32;
        if e.weight <= ta.min(tb) {
            forest.join(ra, rb, e.weight);
        }
    }
    for e in edges.iter() {
        let (ra, rb) = (forest.find(e.a), forest.find(e.b));
        if ra != rb && (forest.size[ra as usize] < min_size || forest.size[rb as usize] < min_size) {
            forest.join(ra, rb, e.weight);
        }
    }
    let mut of_root = vec![u32::MAX; n];
    let mut next = 0u32;
    (0..n as u32)
        .map(|i| {
            let r = forest.find(i) as usize;
            if of_root[r] == u32::MAX {
                of_root[r] = next;
                next += 1;
            }
            of_root[r]
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn chain(weights: &[f32]) -> Vec<Edge> {
        weights.iter().enumerate().map(|(i, &w)| Edge { weight: w, a: i as u32, b: i as u32 + 1 }).collect()
    }

    #[test]
    fn a_strong_boundary_separates_two_smooth_runs() {
        // Two runs of 10 elements with small internal steps, joined by one large step.
        let mut w = vec![0.01; 19];
        w[9] = 0.8;
        let labels = segment(20, &mut chain(&w), 0.5, 1);
        assert!(labels[..10].iter().all(|&l| l == 0), "{labels:?}");
        assert!(labels[10..].iter().all(|&l| l == 1), "{labels:?}");
    }

    #[test]
    fn a_larger_threshold_merges_more() {
        let mut w = vec![0.01; 19];
        w[9] = 0.8;
        let labels = segment(20, &mut chain(&w), 20.0, 1);
        assert!(labels.iter().all(|&l| l == 0), "{labels:?}");
    }

    #[test]
    fn small_components_join_their_lightest_neighbour() {
        // Element 0 is cut off from the run by a heavy edge, element 21 has no edges at all.
        let mut w = vec![0.01; 20];
        w[0] = 0.9;
        let mut edges = chain(&w);
        let labels = segment(22, &mut edges, 0.05, 3);
        assert_eq!(labels[0], labels[1], "{labels:?}");
        assert_ne!(labels[21], labels[1]);
        assert_eq!(*labels.iter().max().unwrap(), 1);
    }

    #[test]
    fn no_elements_give_no_segments() {
        assert!(segment(0, &mut [], 1.0, 1).is_empty());
    }
}
