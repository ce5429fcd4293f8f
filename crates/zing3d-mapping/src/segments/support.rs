//! Support surfaces: the level, flat segments of one table top, counter, shelf or mattress, joined.
//!
//! Colour (a two-tone top, a placemat), depth noise or what stands on a surface (the sink in a
//! counter, the mug on a table, the pillow on a bed) cut it into several segments. A piece near the
//! object standing on it lies wholly inside that object's boxes and, by nesting, would go to it: the
//! sink's node then holds a strip of counter top and the counter's node lacks it, both centroids
//! pulled off. Joined into one surface, the vote asks who holds the surface, not the piece
//! ([`super::votes`]): the counter's boxes hold most of it, the sink's a small share.
//!
//! A segment is level when its voxels' heights spread by at most
//! [`SegmentConfig::support_thickness_m`] (RMS along up); two adjacent level segments (a voxel edge
//! of the segmentation between them) whose mean heights differ by at most
//! [`SegmentConfig::support_step_m`] lie on one surface. Structure (the floor) is left out: a rug
//! or a box on the floor is decided by the structure rules.

use zing3d_geometry::nalgebra::Vector3;

use super::felzenszwalb::Edge;
use super::{ChunkSegments, Moments, Segment, SegmentConfig};

/// The support surfaces of a chunk's segments.
#[derive(Debug, Clone, Default)]
pub(crate) struct Support {
    /// The surface of each segment: the id of one of its segments (a segment alone is its own).
    pub group_of: Vec<u32>,
    /// Segments in each surface, indexed by surface id (1 for a segment alone, 0 for ids no
    /// surface has).
    pub members: Vec<u32>,
    /// Per segment: (mean height along up, RMS spread of its heights), metres, where measured.
    pub heights: Vec<Option<(f32, f32)>>,
    /// Heights of the storeys' floors along up the structure model knows, metres.
    pub floors_m: Vec<f32>,
}

impl Support {
    /// Every segment alone.
    pub(crate) fn alone(segments: usize) -> Self {
        Self {
            group_of: (0..segments as u32).collect(),
            members: vec![1; segments],
            heights: Vec::new(),
            floors_m: Vec::new(),
        }
    }

    /// Whether segment `s` lies on a surface of more than one segment.
    pub(crate) fn is_shared(&self, s: u32) -> bool {
        self.group_of.get(s as usize).is_some_and(|&g| self.members[g as usize] > 1)
    }

    /// Joins the level segments off structure that meet across `edges` (voxel adjacency) at one height.
    pub(super) fn find(
        segments: &[Segment],
        moments: &[Moments],
        up: &Vector3<f64>,
        edges: &[Edge],
        segment_of_voxel: &[u32],
        cfg: &SegmentConfig,
    ) -> Self {
        let mut out = Self::alone(segments.len());
        if moments.len() != segments.len() {
            return out;
        }
        let thickness = f64::from(cfg.support_thickness_m);
        out.heights = moments
            .iter()
            .map(|m| (m.n > 0.0).then(|| (up.dot(&m.mean()) as f32, m.rms_along(up) as f32)))
            .collect();
        // The height of each level segment off structure.
        let height: Vec<Option<f64>> = segments
            .iter()
            .zip(moments)
            .map(|(s, m)| {
                (!s.structural && m.n > 0.0 && m.rms_along(up) <= thickness).then(|| up.dot(&m.mean()))
            })
            .collect();
        let step = f64::from(cfg.support_step_m);
        let parent = &mut out.group_of;
        for e in edges {
            let (Some(&a), Some(&b)) =
                (segment_of_voxel.get(e.a as usize), segment_of_voxel.get(e.b as usize))
            else {
                continue;
            };
            if a == b {
                continue;
            }
            let (Some(ha), Some(hb)) = (height[a as usize], height[b as usize]) else { continue };
            if (ha - hb).abs() > step {
                continue;
            }
            let (ra, rb) = (root(parent, a), root(parent, b));
            if ra != rb {
                parent[ra.max(rb) as usize] = ra.min(rb);
            }
        }
        for s in 0..parent.len() as u32 {
            let r = root(parent, s);
            parent[s as usize] = r;
        }
        out.members = vec![0; segments.len()];
        for &g in &out.group_of {
            out.members[g as usize] += 1;
        }
        out
    }
}

/// The level segments of `won` at the foot of the object's upright parts: what it stands on (the
/// counter top around a sink, the table top under a mug, the mattress under a pillow), won because
/// its boxes hold them wholly when the object under it was not named. The foot is the lowest bottom
/// of its segments that are not level (mean height less `sqrt(3)` times the RMS spread of their
/// heights, the bottom of a uniform upright strip); a level segment within
/// [`SegmentConfig::support_step_m`] of the foot, or below it, is left out, unless it lies on a
/// storey's floor. An object of level segments only (a book lying flat, a table top seen from
/// above) keeps them.
pub(super) fn stood_on(segments: &ChunkSegments, won: &[u32], cfg: &SegmentConfig) -> Vec<u32> {
    let thickness = cfg.support_thickness_m;
    let height = |s: u32| segments.support.heights.get(s as usize).copied().flatten();
    let foot = won
        .iter()
        .filter_map(|&s| height(s).filter(|(_, rms)| *rms > thickness))
        .map(|(h, rms)| h - 3f32.sqrt() * rms)
        .fold(f32::INFINITY, f32::min);
    let top = won
        .iter()
        .filter_map(|&s| height(s).filter(|(_, rms)| *rms > thickness))
        .map(|(h, rms)| h + 3f32.sqrt() * rms)
        .fold(f32::NEG_INFINITY, f32::max);
    if !foot.is_finite() {
        return Vec::new();
    }
    // What lies on the floor (a rug, a mat) is an object, not what another stands on.
    let on_floor = |h: f32| segments.support.floors_m.iter().any(|f| (h - f).abs() <= FLOOR_BAND_M);
    won.iter()
        .copied()
        .filter(|&s| {
            !segments.segments[s as usize].structural
                && height(s).is_some_and(|(h, rms)| {
                    rms <= thickness && h <= foot + cfg.support_step_m && top >= h + RISE_M && !on_floor(h)
                })
        })
        .collect()
}

/// An object stands on a surface when its upright parts rise at least this above it, metres: more
/// than a remote, a phone or a book lying flat.
pub(super) const RISE_M: f32 = 0.05;

/// Level segments within this of a storey's floor lie on the floor, metres (a rug, a mat).
const FLOOR_BAND_M: f32 = 0.05;

/// The root of `s` in the union-find forest `parent`, halving the path on the way.
fn root(parent: &mut [u32], mut s: u32) -> u32 {
    while parent[s as usize] != s {
        let up = parent[parent[s as usize] as usize];
        parent[s as usize] = up;
        s = up;
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    fn level(x0: f64, y0: f64, size: f64, z: f64) -> Moments {
        let mut m = Moments::default();
        for i in 0..6 {
            for j in 0..6 {
                let p = Vector3::new(x0 + size * f64::from(i) / 5.0, y0 + size * f64::from(j) / 5.0, z);
                m.add(&p, p.z);
            }
        }
        m
    }

    fn upright(x0: f64, z0: f64, z1: f64) -> Moments {
        let mut m = Moments::default();
        for i in 0..6 {
            for j in 0..6 {
                let p = Vector3::new(x0 + 0.1 * f64::from(i), 0.0, z0 + (z1 - z0) * f64::from(j) / 5.0);
                m.add(&p, p.z);
            }
        }
        m
    }

    #[test]
    fn adjacent_level_pieces_at_one_height_are_one_surface() {
        let cfg = SegmentConfig::default();
        // Segments 0-1: two halves of a table top at 0.75 m; 2: a placemat on it, 5 mm proud; 3: the
        // table's front, upright; 4: a shelf 4 cm lower, adjacent to 1; 5: the floor (structure);
        // 6: level, at the table's height, but meeting none of them.
        let moments = [
            level(0.0, 0.0, 0.5, 0.75),
            level(0.5, 0.0, 0.5, 0.75),
            level(0.2, 0.2, 0.1, 0.755),
            upright(0.0, 0.4, 0.75),
            level(1.0, 0.0, 0.3, 0.71),
            level(0.0, 0.0, 3.0, 0.0),
            level(3.0, 3.0, 0.3, 0.75),
        ];
        let segments: Vec<Segment> = (0..7).map(|i| Segment { voxels: 36, structural: i == 5 }).collect();
        // One voxel edge between each pair listed; segment 0's voxels are 0..10, 1's 10..20, ...
        let segment_of_voxel: Vec<u32> = (0..70).map(|v| v / 10).collect();
        let edge = |a: u32, b: u32| Edge { weight: 0.0, a: a * 10, b: b * 10 };
        let edges = [edge(0, 1), edge(1, 2), edge(0, 3), edge(1, 4), edge(0, 5), edge(0, 0)];
        let support = Support::find(&segments, &moments, &Vector3::z(), &edges, &segment_of_voxel, &cfg);
        let g = &support.group_of;
        assert_eq!((g[0], g[1], g[2]), (0, 0, 0), "{g:?}");
        assert_eq!(support.members[0], 3);
        for s in [3, 4, 5, 6] {
            assert_eq!(g[s], s as u32, "segment {s} stays alone: {g:?}");
            assert!(!support.is_shared(s as u32));
        }
        assert!(support.is_shared(2));
        // Off, or without moments, every segment is alone.
        let none = Support::find(&segments, &[], &Vector3::z(), &edges, &segment_of_voxel, &cfg);
        assert!((0..7).all(|s| !none.is_shared(s)));
        assert!(!Support::alone(3).is_shared(7), "an id out of range is no surface");
    }
}
