//! The spatial index: a uniform hash grid over object boxes.
//!
//! Space is cut into cubes of side `cell_m`; an object is registered in every cell its axis-aligned box
//! touches. A query visits the cells of its (inflated) box, gathers the objects registered there and keeps
//! those whose boxes really overlap. Objects that would span more than [`MAX_CELLS_PER_OBJECT`] cells
//! (huge or infinite boxes) go to an "oversized" list that every query checks; queries spanning more cells
//! than there are objects fall back to a scan. Boxes with a NaN coordinate, or inverted (min > max on an
//! axis), overlap nothing and are not indexed.

use std::collections::{BTreeSet, HashMap};

use zing3d_geometry::Aabb;

use crate::ids::ObjectId;

/// Objects touching more cells than this are kept in the oversized list rather than in cells.
pub const MAX_CELLS_PER_OBJECT: u128 = 512;

/// Whether two boxes overlap or touch. False when either has a NaN coordinate or is inverted.
///
/// This is the predicate of [`crate::SceneGraph::objects_near`]: an object is near a query box with
/// margin `m` when `boxes_overlap(object_box, &query.inflated(m))`.
pub fn boxes_overlap(a: &Aabb, b: &Aabb) -> bool {
    (0..3)
        .all(|i| a.min[i] <= a.max[i] && b.min[i] <= b.max[i] && a.min[i] <= b.max[i] && b.min[i] <= a.max[i])
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
struct CellRange {
    lo: [i64; 3],
    hi: [i64; 3],
}

impl CellRange {
    fn count(&self) -> u128 {
        (0..3)
            .map(|a| (i128::from(self.hi[a]) - i128::from(self.lo[a]) + 1).max(0) as u128)
            .fold(1u128, u128::saturating_mul)
    }

    fn for_each(&self, mut f: impl FnMut([i64; 3])) {
        for i in self.lo[0]..=self.hi[0] {
            for j in self.lo[1]..=self.hi[1] {
                for k in self.lo[2]..=self.hi[2] {
                    f([i, j, k]);
                }
            }
        }
    }
}

#[derive(Debug, Clone, Copy, PartialEq)]
enum Placement {
    Cells(CellRange),
    Oversized,
    Unindexed,
}

#[derive(Debug, Clone)]
struct Entry {
    bbox: Aabb,
    placement: Placement,
}

/// A uniform hash grid of object boxes.
#[derive(Debug, Clone)]
pub(crate) struct SpatialIndex {
    inv_cell: f64,
    cells: HashMap<[i64; 3], Vec<ObjectId>>,
    entries: HashMap<ObjectId, Entry>,
    oversized: BTreeSet<ObjectId>,
}

impl SpatialIndex {
    /// An empty index with cells of side `cell_m` (validated by the caller to be positive and finite).
    pub(crate) fn new(cell_m: f64) -> Self {
        Self {
            inv_cell: 1.0 / cell_m,
            cells: HashMap::new(),
            entries: HashMap::new(),
            oversized: BTreeSet::new(),
        }
    }

    fn cell_range(&self, b: &Aabb) -> Option<CellRange> {
        if !(0..3).all(|a| b.min[a] <= b.max[a]) {
            return None; // NaN or inverted
        }
        // `as` saturates, so infinite boxes give huge ranges rather than wrapping.
        let cell = |v: f64| (v * self.inv_cell).floor() as i64;
        Some(CellRange {
            lo: [cell(b.min.x), cell(b.min.y), cell(b.min.z)],
            hi: [cell(b.max.x), cell(b.max.y), cell(b.max.z)],
        })
    }

    fn placement(&self, b: &Aabb) -> Placement {
        match self.cell_range(b) {
            None => Placement::Unindexed,
            Some(r) if r.count() > MAX_CELLS_PER_OBJECT => Placement::Oversized,
            Some(r) => Placement::Cells(r),
        }
    }

    /// Registers (or re-registers) an object's box.
    pub(crate) fn insert(&mut self, id: ObjectId, bbox: Aabb) {
        let placement = self.placement(&bbox);
        if let Some(e) = self.entries.get_mut(&id)
            && e.placement == placement
        {
            e.bbox = bbox;
            return;
        }
        self.remove(id);
        match placement {
            Placement::Cells(r) => r.for_each(|c| self.cells.entry(c).or_default().push(id)),
            Placement::Oversized => {
                self.oversized.insert(id);
            }
            Placement::Unindexed => {}
        }
        self.entries.insert(id, Entry { bbox, placement });
    }

    /// Forgets an object (no-op if absent).
    pub(crate) fn remove(&mut self, id: ObjectId) {
        let Some(entry) = self.entries.remove(&id) else {
            return;
        };
        match entry.placement {
            Placement::Cells(r) => r.for_each(|c| {
                if let Some(ids) = self.cells.get_mut(&c) {
                    if let Some(pos) = ids.iter().position(|&x| x == id) {
                        ids.swap_remove(pos);
                    }
                    if ids.is_empty() {
                        self.cells.remove(&c);
                    }
                }
            }),
            Placement::Oversized => {
                self.oversized.remove(&id);
            }
            Placement::Unindexed => {}
        }
    }

    /// Objects whose boxes overlap `query` grown by `margin_m`, sorted by id.
    pub(crate) fn query(&self, query: &Aabb, margin_m: f64) -> Vec<ObjectId> {
        let q = query.inflated(margin_m);
        let mut out = Vec::new();
        match self.cell_range(&q) {
            None => {}
            Some(r) if r.count() > self.entries.len() as u128 => {
                out.extend(
                    self.entries.iter().filter(|(_, e)| boxes_overlap(&e.bbox, &q)).map(|(&id, _)| id),
                );
            }
            Some(r) => {
                r.for_each(|c| {
                    if let Some(ids) = self.cells.get(&c) {
                        for id in ids {
                            if self.entries.get(id).is_some_and(|e| boxes_overlap(&e.bbox, &q)) {
                                out.push(*id);
                            }
                        }
                    }
                });
                for id in &self.oversized {
                    if self.entries.get(id).is_some_and(|e| boxes_overlap(&e.bbox, &q)) {
                        out.push(*id);
                    }
                }
            }
        }
        out.sort_unstable();
        out.dedup();
        out
    }

    /// Number of registered objects (indexed or not).
    #[cfg(test)]
    pub(crate) fn len(&self) -> usize {
        self.entries.len()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Point3;
    use proptest::prelude::*;

    fn aabb(c: (f64, f64, f64), half: f64) -> Aabb {
        Aabb::new(
            Point3::new(c.0 - half, c.1 - half, c.2 - half),
            Point3::new(c.0 + half, c.1 + half, c.2 + half),
        )
    }

    #[test]
    fn odd_boxes_are_handled() {
        let mut idx = SpatialIndex::new(1.0);
        idx.insert(ObjectId(0), aabb((0.0, 0.0, 0.0), 0.2));
        idx.insert(ObjectId(1), aabb((0.0, 0.0, 0.0), 1e6)); // oversized
        idx.insert(
            ObjectId(2),
            Aabb { min: Point3::new(f64::NAN, 0.0, 0.0), max: Point3::new(1.0, 1.0, 1.0) },
        );
        idx.insert(
            ObjectId(3),
            Aabb { min: Point3::new(f64::NEG_INFINITY, 0.0, 0.0), max: Point3::new(f64::INFINITY, 0.1, 0.1) },
        );
        let q = aabb((0.0, 0.0, 0.0), 0.1);
        assert_eq!(idx.query(&q, 0.0), [ObjectId(0), ObjectId(1), ObjectId(3)]);
        assert_eq!(idx.query(&aabb((50.0, 0.0, 0.0), 0.1), 0.0), [ObjectId(1), ObjectId(3)]);
        // A query covering everything takes the scan path.
        let all = Aabb { min: Point3::new(-1e300, -1e300, -1e300), max: Point3::new(1e300, 1e300, 1e300) };
        assert_eq!(idx.query(&all, 0.0), [ObjectId(0), ObjectId(1), ObjectId(3)]);
        idx.remove(ObjectId(1));
        idx.remove(ObjectId(1));
        assert_eq!(idx.query(&q, 0.5), [ObjectId(0), ObjectId(3)]);
        assert_eq!(idx.len(), 3);
        // Moving an object re-registers it.
        idx.insert(ObjectId(0), aabb((10.0, 10.0, 10.0), 0.2));
        assert_eq!(idx.query(&q, 0.5), [ObjectId(3)]);
        assert_eq!(idx.query(&aabb((10.0, 10.0, 10.5), 0.0), 0.3), [ObjectId(0)]);
        assert!(idx.query(&q, -1.0).is_empty(), "a negative margin can invert the query");
    }

    proptest! {
        #[test]
        fn index_matches_brute_force(
            boxes in proptest::collection::vec(((-20.0f64..20.0, -20.0f64..20.0, -3.0f64..3.0), 0.0f64..3.0), 1..80),
            removals in proptest::collection::vec(0usize..80, 0..20),
            queries in proptest::collection::vec(((-25.0f64..25.0, -25.0f64..25.0, -4.0f64..4.0), 0.0f64..6.0, 0.0f64..2.0), 1..20),
            cell in 0.25f64..4.0,
        ) {
            let mut idx = SpatialIndex::new(cell);
            let mut live: Vec<(ObjectId, Aabb)> = Vec::new();
            for (i, (c, h)) in boxes.iter().enumerate() {
                let b = aabb(*c, *h);
                idx.insert(ObjectId(i as u32), b);
                live.push((ObjectId(i as u32), b));
            }
            for r in removals {
                let id = ObjectId(r as u32);
                idx.remove(id);
                live.retain(|(x, _)| *x != id);
            }
            for (c, h, margin) in queries {
                let q = aabb(c, h);
                let expected: Vec<ObjectId> = live
                    .iter()
                    .filter(|(_, b)| b.intersection(&q.inflated(margin)).is_some())
                    .map(|(id, _)| *id)
                    .collect();
                prop_assert_eq!(idx.query(&q, margin), expected);
            }
        }
    }
}
