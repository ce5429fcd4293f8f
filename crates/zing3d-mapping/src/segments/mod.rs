//! Class-agnostic 3D segments of a chunk, which the VLM's boxes vote on (`docs/mapping.md`,
//! "Grounding on segments").
//!
//! ```text
//! fuse     <- every view's depth, sampled on a grid, back-projected into one voxel grid with the
//!             mean normal and colour of each voxel; samples just behind depth edges (mixed pixels)
//!             are left out
//! segment  <- graph-based segmentation over 26-neighbour voxel adjacency, weights from the normal
//!             angle (concave creases count fully, convex ones less) and the colour difference
//! mark     <- segments lying mostly on the floor, ceiling or walls are structure; so are the
//!             segments lying in the plane of a structural wall segment (the wall behind a lamp or
//!             beside a bookcase, where the structure model has not seen the wall from floor to top)
//! see      <- each view sees exactly the voxels its own samples fell in (its visible set)
//! vote     <- per object and view, a visible segment scores the share of its samples inside the box;
//!             scores average over the object's views that see the segment ([`votes`])
//! ```

mod felzenszwalb;
mod support;
#[cfg(test)]
pub(crate) mod test_scene;
pub(crate) mod votes;

use rustc_hash::{FxHashMap, FxHashSet};
use serde::{Deserialize, Serialize};
use zing3d_geometry::Frame;
use zing3d_geometry::nalgebra::{Matrix3, Point3, Vector3};

use crate::structure::Structure;
use felzenszwalb::Edge;
pub(crate) use support::Support;

/// No voxel (a sample without valid depth, or at a depth edge).
pub(crate) const NO_VOXEL: u32 = u32::MAX;

/// The 13 forward offsets of the 26-neighbourhood: each voxel pair once.
const FORWARD: [[i32; 3]; 13] = [
    [1, 0, 0],
    [0, 1, 0],
    [0, 0, 1],
    [1, 1, 0],
    [1, -1, 0],
    [1, 0, 1],
    [1, 0, -1],
    [0, 1, 1],
    [0, 1, -1],
    [1, 1, 1],
    [1, 1, -1],
    [1, -1, 1],
    [1, -1, -1],
];

/// Settings of segment grounding.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct SegmentConfig {
    /// Voxel size of the chunk's segmentation grid, metres. A few samples per voxel at the sampling
    /// stride keep neighbouring voxels adjacent out to 4-5 m.
    pub voxel_m: f32,
    /// Sample every n-th pixel of each view in both directions. Object masks are then refined to the
    /// lift's pixel grid (`depth_layer.pixel_stride`), so this sets the cost, not the resolution.
    pub pixel_stride: u32,
    /// A sample is on the far side of a depth edge (left out, likely a mixed pixel) when a
    /// neighbouring sample is nearer by more than `edge_abs_m + edge_rel * depth * pixel_stride`,
    /// metres.
    pub edge_abs_m: f32,
    /// Relative part of the depth-edge threshold, per pixel of stride.
    pub edge_rel: f32,
    /// Weight of the colour difference (0..1, the RGB distance over its largest value) against the
    /// normal term (`1 - cos` of the normals' angle, 0..2).
    pub colour_weight: f32,
    /// Convex creases (normals turning away from each other, as a box's edges) weigh the normal term
    /// times this: parts of one object meet in convex creases, an object meets what it stands on or
    /// leans against in concave ones.
    pub convex_factor: f32,
    /// The segmentation's scale `k`: an edge joins two segments when its weight is within their
    /// internal difference plus `k / size` (size in voxels). Larger: fewer, larger segments.
    pub threshold: f32,
    /// Segments smaller than this (voxels) join their most similar neighbour.
    pub min_voxels: u32,
    /// Extend structure along wall planes: a segment lying in the plane of a structural wall
    /// segment of the chunk is structure too.
    pub wall_planes: bool,
    /// A wall plane comes from a structural segment of at least this many voxels ...
    pub wall_plane_min_voxels: u32,
    /// ... that is vertical (the plane's normal within this of horizontal: `|normal . up|` at most
    /// this) ...
    pub wall_plane_max_tilt: f32,
    /// ... and flat: its voxels lie within this RMS distance of their plane, metres (depth noise at
    /// 3-4 m, over 3 cm voxels).
    pub wall_plane_thickness_m: f32,
    /// A segment whose voxels lie within this RMS distance of a wall plane is on the wall, metres:
    /// less than furniture standing against a wall keeps of its front from it, more than a picture
    /// stands out.
    pub wall_plane_distance_m: f32,
    /// A segment that rises higher than furniture is wall: vertical and flat as a wall plane is, of
    /// at least [`SegmentConfig::wall_plane_min_voxels`], reaching above the structure model's
    /// `structure.wall_min_height_m` over the floor and at least [`SegmentConfig::wall_min_width_m`]
    /// wide. The structure model learns a wall column by column where it saw it run from the floor or
    /// the ceiling; a wall seen above a sofa, or cut at its top by the view, is found here in one piece.
    pub tall_walls: bool,
    /// Least width of a tall wall segment along the wall, metres: wider than a door frame or the
    /// side of a tall cabinet.
    pub wall_min_width_m: f32,
    /// A segment is structure when at least this share of its voxels lies on the floor, ceiling or
    /// walls of the structure model.
    pub structural_share: f32,
    /// A segment takes part in a view's vote when the view has at least this many samples on it.
    pub min_visible_samples: u32,
    /// An object whose own segments stand more than this in front of the structure its boxes hold
    /// (median sample depths) does not claim that structure, metres: a lamp or a coat rack before a
    /// wall stands 15 cm or more from it, a towel, a picture or a rug lies within a few centimetres.
    pub structure_front_m: f32,
    /// Least vote score for an object to claim a whole segment: on average over the views that see
    /// it, at least this share of the segment's samples lies inside the object's box.
    pub min_score: f32,
    /// Least score to claim a structural segment (a picture, a rug, a wall-mounted screen lies on
    /// structure: claimed only when it lies within the boxes almost wholly).
    pub structural_min_score: f32,
    /// An object's segments lie within this many times its box's larger side (in metres, at the
    /// depth of its front) behind its front surface in a view: a segment farther behind in most of
    /// the views that hold it inside the box is background seen past the object (the carpet
    /// through a chair's slats), not part of it.
    pub depth_extent_factor: f32,
    /// The least such depth extent, metres.
    pub min_depth_extent_m: f32,
    /// The object's front in a view is the nearest depth layer of its samples in the box holding at
    /// least this share of them (thin things crossing the box in front hold less).
    pub front_min_share: f32,
    /// Candidates within this of the best score contest a segment by nesting: the one with the
    /// smaller boxes wins (a mug on a table, a sink in a counter, a cushion on a sofa).
    pub nesting_margin: f32,
    /// An object that won less than this share of the samples (inside its boxes) of the segments it
    /// qualified for, the rest going to other objects, is outvoted: mis-grounded on what they are.
    pub outvoted_share: f32,
    /// An object that claims no whole segment takes the part inside its boxes of segments nobody
    /// claims when it scores at least this on them (a row of identical cabinet doors fused into one
    /// front): otherwise it is ungrounded.
    pub partial_min_score: f32,
    /// The lifted object keeps each cluster of its points (apart from the others by more than
    /// `lift.cluster_radius_voxels`) with at least this share of the largest one's points: a plant's
    /// pot and its leaves, a chair's back and seat stand apart; crumbs of other things its segments
    /// took in do not stay.
    pub part_share: f32,
    /// Join the level, flat segments of one support surface (a table top, a counter, a shelf, a
    /// mattress that colour, noise or what stands on it cut apart) into one surface for the vote: an
    /// object that holds little of the whole surface inside its boxes does not win a piece of it
    /// from an object that holds most of it (the counter around a sink, the table top under a mug).
    pub support_surfaces: bool,
    /// A segment is level when its voxels' heights spread by at most this (RMS along up), metres.
    pub support_thickness_m: f32,
    /// Adjacent level segments whose mean heights differ by at most this lie on one surface, metres.
    pub support_step_m: f32,
}

impl Default for SegmentConfig {
    fn default() -> Self {
        Self {
            voxel_m: 0.03,
            pixel_stride: 4,
            edge_abs_m: 0.03,
            edge_rel: 0.01,
            colour_weight: 0.5,
            convex_factor: 0.3,
            threshold: 0.4,
            min_voxels: 4,
            wall_planes: true,
            wall_plane_min_voxels: 50,
            wall_plane_max_tilt: 0.2,
            wall_plane_thickness_m: 0.03,
            wall_plane_distance_m: 0.04,
            tall_walls: true,
            wall_min_width_m: 1.0,
            structural_share: 0.6,
            min_visible_samples: 2,
            structure_front_m: 0.1,
            min_score: 0.5,
            structural_min_score: 0.9,
            depth_extent_factor: 1.5,
            min_depth_extent_m: 0.3,
            front_min_share: 0.25,
            nesting_margin: 0.15,
            outvoted_share: 0.25,
            partial_min_score: 0.25,
            part_share: 0.25,
            support_surfaces: true,
            support_thickness_m: 0.02,
            support_step_m: 0.02,
        }
    }
}

impl SegmentConfig {
    /// The depth-edge threshold between neighbouring samples at `depth_m`, metres: `edge_abs_m +
    /// edge_rel * depth * pixel_stride`.
    pub(crate) fn edge_limit_m(&self, depth_m: f32) -> f32 {
        self.edge_abs_m + self.edge_rel * depth_m * self.pixel_stride.max(1) as f32
    }

    /// Checks ranges.
    ///
    /// # Errors
    /// The first value out of range, named by its path in the settings file.
    pub fn validate(&self) -> Result<(), String> {
        use crate::config::{at_least, non_negative, positive, share};
        positive("segments.voxel_m", self.voxel_m)?;
        at_least("segments.pixel_stride", self.pixel_stride, 1)?;
        non_negative("segments.edge_abs_m", self.edge_abs_m)?;
        non_negative("segments.edge_rel", self.edge_rel)?;
        non_negative("segments.colour_weight", self.colour_weight)?;
        share("segments.convex_factor", self.convex_factor)?;
        non_negative("segments.threshold", self.threshold)?;
        at_least("segments.min_voxels", self.min_voxels, 1)?;
        at_least("segments.wall_plane_min_voxels", self.wall_plane_min_voxels, 3)?;
        share("segments.wall_plane_max_tilt", self.wall_plane_max_tilt)?;
        non_negative("segments.wall_plane_thickness_m", self.wall_plane_thickness_m)?;
        non_negative("segments.wall_plane_distance_m", self.wall_plane_distance_m)?;
        non_negative("segments.wall_min_width_m", self.wall_min_width_m)?;
        share("segments.structural_share", self.structural_share)?;
        at_least("segments.min_visible_samples", self.min_visible_samples, 1)?;
        non_negative("segments.structure_front_m", self.structure_front_m)?;
        share("segments.min_score", self.min_score)?;
        share("segments.structural_min_score", self.structural_min_score)?;
        positive("segments.depth_extent_factor", self.depth_extent_factor)?;
        non_negative("segments.min_depth_extent_m", self.min_depth_extent_m)?;
        share("segments.front_min_share", self.front_min_share)?;
        share("segments.nesting_margin", self.nesting_margin)?;
        share("segments.outvoted_share", self.outvoted_share)?;
        share("segments.partial_min_score", self.partial_min_score)?;
        share("segments.part_share", self.part_share)?;
        non_negative("segments.support_thickness_m", self.support_thickness_m)?;
        non_negative("segments.support_step_m", self.support_step_m)?;
        Ok(())
    }
}

/// One fused voxel.
#[derive(Debug, Clone, Copy, Default)]
struct Voxel {
    position_sum: [f32; 3],
    normal_sum: [f32; 3],
    colour_sum: [f32; 3],
    samples: u32,
}

impl Voxel {
    fn mean(&self) -> Vector3<f32> {
        let n = self.samples.max(1) as f32;
        Vector3::new(self.position_sum[0] / n, self.position_sum[1] / n, self.position_sum[2] / n)
    }

    fn normal(&self) -> Vector3<f32> {
        let v = Vector3::from(self.normal_sum);
        let norm = v.norm();
        if norm > 0.0 { v / norm } else { Vector3::zeros() }
    }

    fn colour(&self) -> Vector3<f32> {
        Vector3::from(self.colour_sum) / self.samples.max(1) as f32
    }
}

/// A fused voxel's means, computed once for the edges that read them (each voxel has up to 26).
#[derive(Debug, Clone, Copy)]
struct VoxelMeans {
    position: Vector3<f32>,
    /// Unit normal, or zero where the samples had none.
    normal: Vector3<f32>,
    colour: Vector3<f32>,
}

impl From<&Voxel> for VoxelMeans {
    fn from(v: &Voxel) -> Self {
        Self { position: v.mean(), normal: v.normal(), colour: v.colour() }
    }
}

/// What one view sees: the voxel of each of its samples.
#[derive(Debug, Clone)]
pub(crate) struct ViewSamples {
    /// Samples per row and rows.
    pub cols: u32,
    /// Rows of samples.
    pub rows: u32,
    /// Voxel of each sample, row-major; [`NO_VOXEL`] where none.
    pub voxel: Vec<u32>,
    /// Depth of each sample, metres (0 where none).
    pub depth: Vec<f32>,
    /// Horizontal focal length of the view, pixels.
    pub fx: f32,
    /// Samples of the view on each segment, indexed by segment (filled by [`ChunkSegments::build`]).
    pub visible: FxHashMap<u32, u32>,
    /// Samples of the view on each support surface of more than one segment, by its group
    /// ([`Support::group_of`]).
    pub visible_support: FxHashMap<u32, u32>,
}

/// One segment.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Segment {
    /// Voxels in it.
    pub voxels: u32,
    /// Whether it lies on the floor, ceiling or walls.
    pub structural: bool,
}

/// The chunk's class-agnostic segments and what each view sees of them.
#[derive(Debug, Clone)]
pub(crate) struct ChunkSegments {
    /// The sampling stride, pixels.
    pub stride: u32,
    /// Segment of each voxel.
    pub segment_of_voxel: Vec<u32>,
    /// The segments.
    pub segments: Vec<Segment>,
    /// The support surfaces the segments form.
    pub support: Support,
    /// Per frame of the chunk, in chunk order.
    pub views: Vec<ViewSamples>,
    /// Voxel of each packed voxel key ([`ChunkSegments::segment_at`]).
    index: FxHashMap<u64, u32>,
    /// One over the voxel size, per metre.
    inv_voxel: f32,
}

impl ChunkSegments {
    /// Fuses and segments the chunk's frames (`min_depth_m..max_depth_m` accepted).
    pub(crate) fn build(
        frames: &[Frame],
        structure: &Structure,
        cfg: &SegmentConfig,
        depth_range: (f32, f32),
    ) -> Self {
        let stride = cfg.pixel_stride.max(1);
        let inv_voxel = 1.0 / cfg.voxel_m;
        let mut index: FxHashMap<u64, u32> = FxHashMap::default();
        let mut voxels: Vec<Voxel> = Vec::new();
        let mut keys: Vec<[i32; 3]> = Vec::new();
        let mut views = Vec::with_capacity(frames.len());
        for frame in frames {
            // Neighbouring samples mostly fall in one voxel: the last one is looked up first.
            let mut last: Option<(u64, u32)> = None;
            let samples = fuse_view(frame, cfg, depth_range, |p, n, c| {
                let key = [
                    (p.x * inv_voxel).floor() as i32,
                    (p.y * inv_voxel).floor() as i32,
                    (p.z * inv_voxel).floor() as i32,
                ];
                let packed = pack(key);
                let i = match last {
                    Some((k, i)) if k == packed => i,
                    _ => *index.entry(packed).or_insert_with(|| {
                        voxels.push(Voxel::default());
                        keys.push(key);
                        (voxels.len() - 1) as u32
                    }),
                };
                last = Some((packed, i));
                let v = &mut voxels[i as usize];
                for a in 0..3 {
                    v.position_sum[a] += p[a];
                    v.normal_sum[a] += n[a];
                    v.colour_sum[a] += c[a];
                }
                v.samples += 1;
                i
            });
            views.push(samples);
        }
        // The 26-neighbours by a merge of the sorted keys with themselves shifted by each forward
        // offset (packed keys keep the order under a shift): sequential passes instead of hash
        // probes scattered over the table.
        let means: Vec<VoxelMeans> = voxels.iter().map(VoxelMeans::from).collect();
        let mut sorted: Vec<(u64, u32)> =
            keys.iter().enumerate().map(|(i, k)| (pack(*k), i as u32)).collect();
        sorted.sort_unstable();
        let mut edges = Vec::with_capacity(voxels.len() * 4);
        for d in FORWARD {
            let shift = pack(d).wrapping_sub(pack([0, 0, 0]));
            let mut j = 0usize;
            for &(key, i) in &sorted {
                let target = key.wrapping_add(shift);
                while j < sorted.len() && sorted[j].0 < target {
                    j += 1;
                }
                if j == sorted.len() {
                    break;
                }
                if sorted[j].0 == target {
                    let b = sorted[j].1;
                    let weight = edge_weight(&means[i as usize], &means[b as usize], cfg);
                    edges.push(Edge { weight, a: i, b });
                }
            }
        }
        // Neighbouring samples of one view lie on one surface (depth edges were left out): where the
        // sampling is sparser than the voxels (far surfaces), their voxels are not 26-neighbours,
        // and the image grid connects them.
        let mut grid_pairs: FxHashSet<u64> = FxHashSet::default();
        for view in &views {
            for row in 0..view.rows {
                for col in 0..view.cols {
                    let a = view.voxel[(row * view.cols + col) as usize];
                    if a == NO_VOXEL {
                        continue;
                    }
                    for (c, r) in [(col + 1, row), (col, row + 1)] {
                        if c >= view.cols || r >= view.rows {
                            continue;
                        }
                        let b = view.voxel[(r * view.cols + c) as usize];
                        if b == NO_VOXEL || b == a {
                            continue;
                        }
                        let (ka, kb) = (keys[a as usize], keys[b as usize]);
                        if (0..3).all(|i| (ka[i] - kb[i]).abs() <= 1) {
                            continue;
                        }
                        grid_pairs.insert(u64::from(a.min(b)) << 32 | u64::from(a.max(b)));
                    }
                }
            }
        }
        for pair in grid_pairs {
            let (a, b) = ((pair >> 32) as u32, pair as u32);
            let weight = edge_weight(&means[a as usize], &means[b as usize], cfg);
            edges.push(Edge { weight, a, b });
        }
        let segment_of_voxel = felzenszwalb::segment(voxels.len(), &mut edges, cfg.threshold, cfg.min_voxels);
        tracing::debug!(voxels = voxels.len(), edges = edges.len(), "segmented");
        let count = segment_of_voxel.iter().max().map_or(0, |&m| m as usize + 1);
        let mut sizes = vec![0u32; count];
        let mut on_structure = vec![0u32; count];
        let up = structure.up().up().into_inner();
        let with_moments = cfg.wall_planes || cfg.tall_walls || cfg.support_surfaces;
        let mut moments = vec![Moments::default(); if with_moments { count } else { 0 }];
        for (v, &s) in means.iter().zip(&segment_of_voxel) {
            let mean = v.position.cast::<f64>();
            sizes[s as usize] += 1;
            if structure.is_structural(&Point3::from(mean)) {
                on_structure[s as usize] += 1;
            }
            if let Some(m) = moments.get_mut(s as usize) {
                m.add(&mean, up.dot(&mean));
            }
        }
        let mut segments: Vec<Segment> = sizes
            .iter()
            .zip(&on_structure)
            .map(|(&n, &on)| Segment { voxels: n, structural: on as f32 >= cfg.structural_share * n as f32 })
            .collect();
        if cfg.tall_walls {
            let tall = mark_tall_walls(&mut segments, &moments, &up, |h| structure.wall_top_at(h), cfg);
            tracing::debug!(tall, "segments rising above furniture marked as structure");
        }
        if cfg.wall_planes {
            let extended = extend_wall_planes(&mut segments, &moments, &up, cfg);
            tracing::debug!(extended, "segments on wall planes marked as structure");
        }
        let support = if cfg.support_surfaces {
            let mut support = Support::find(&segments, &moments, &up, &edges, &segment_of_voxel, cfg);
            support.floors_m = structure.storeys().iter().map(|s| s.floor_m as f32).collect();
            support
        } else {
            Support::alone(segments.len())
        };
        for view in &mut views {
            for &v in &view.voxel {
                if v != NO_VOXEL {
                    let s = segment_of_voxel[v as usize];
                    *view.visible.entry(s).or_insert(0) += 1;
                    if support.is_shared(s) {
                        *view.visible_support.entry(support.group_of[s as usize]).or_insert(0) += 1;
                    }
                }
            }
        }
        Self { stride, segment_of_voxel, segments, support, views, index, inv_voxel }
    }

    /// The segment of the voxel that world point `p` falls in, if the chunk's samples fused one there.
    pub(crate) fn segment_at(&self, p: &Vector3<f32>) -> Option<u32> {
        let key = [
            (p.x * self.inv_voxel).floor() as i32,
            (p.y * self.inv_voxel).floor() as i32,
            (p.z * self.inv_voxel).floor() as i32,
        ];
        self.index.get(&pack(key)).map(|&v| self.segment_of_voxel[v as usize])
    }

    /// Number of segments.
    pub(crate) fn len(&self) -> usize {
        self.segments.len()
    }
}

/// Sums of a segment's voxel positions, for its plane.
#[derive(Debug, Clone, Copy)]
struct Moments {
    n: f64,
    sum: Vector3<f64>,
    outer: Matrix3<f64>,
    /// Greatest height along up.
    top: f64,
}

impl Default for Moments {
    fn default() -> Self {
        Self { n: 0.0, sum: Vector3::zeros(), outer: Matrix3::zeros(), top: f64::NEG_INFINITY }
    }
}

impl Moments {
    fn add(&mut self, p: &Vector3<f64>, height: f64) {
        self.n += 1.0;
        self.sum += p;
        self.outer += p * p.transpose();
        self.top = self.top.max(height);
    }

    /// Width of the points along horizontal direction `along` (unit), as a uniform strip of their
    /// variance along it would be: `sqrt(12 var)`.
    fn width_along(&self, along: &Vector3<f64>) -> f64 {
        let mean = self.mean();
        let covariance = self.outer / self.n.max(1.0) - mean * mean.transpose();
        (12.0 * (along.transpose() * covariance * along)[0]).max(0.0).sqrt()
    }

    fn mean(&self) -> Vector3<f64> {
        self.sum / self.n.max(1.0)
    }

    /// RMS spread of the points along direction `along` (unit) about their mean.
    fn rms_along(&self, along: &Vector3<f64>) -> f64 {
        let mean = self.mean();
        let covariance = self.outer / self.n.max(1.0) - mean * mean.transpose();
        (along.transpose() * covariance * along)[0].max(0.0).sqrt()
    }

    /// The plane through the points: unit normal, offset (`normal . p = offset` on it) and the RMS
    /// distance of the points from it.
    fn plane(&self) -> Option<(Vector3<f64>, f64, f64)> {
        if self.n < 3.0 {
            return None;
        }
        let mean = self.mean();
        let covariance = self.outer / self.n - mean * mean.transpose();
        let eigen = covariance.symmetric_eigen();
        let (i, &smallest) = eigen.eigenvalues.iter().enumerate().min_by(|a, b| a.1.total_cmp(b.1))?;
        let normal = eigen.eigenvectors.column(i).into_owned();
        (normal.iter().all(|v| v.is_finite()) && smallest.is_finite())
            .then(|| (normal, normal.dot(&mean), smallest.max(0.0).sqrt()))
    }

    /// RMS distance of the points from the plane `normal . p = offset`.
    fn rms_distance(&self, normal: &Vector3<f64>, offset: f64) -> f64 {
        let mean_square = (normal.transpose() * (self.outer / self.n.max(1.0)) * normal)[0]
            - 2.0 * offset * normal.dot(&self.mean())
            + offset * offset;
        mean_square.max(0.0).sqrt()
    }
}

/// Marks as structure the segments lying in the plane of a structural wall segment: wall planes come
/// from structural segments of [`SegmentConfig::wall_plane_min_voxels`], vertical and flat; a
/// segment off structure whose voxels lie within [`SegmentConfig::wall_plane_distance_m`] (RMS) of
/// one is on that wall. The structure model learns a wall where it saw it from the floor to its top
/// (or the ceiling); the parts of one wall seen only in pieces, behind a lamp or beside a bookcase,
/// would otherwise be free to claim for the box in front of them. Returns how many were marked.
fn extend_wall_planes(
    segments: &mut [Segment],
    moments: &[Moments],
    up: &Vector3<f64>,
    cfg: &SegmentConfig,
) -> usize {
    let planes: Vec<(Vector3<f64>, f64)> = segments
        .iter()
        .zip(moments)
        .filter(|(s, _)| s.structural && s.voxels >= cfg.wall_plane_min_voxels)
        .filter_map(|(_, m)| m.plane())
        .filter(|(normal, _, rms)| {
            normal.dot(up).abs() <= f64::from(cfg.wall_plane_max_tilt)
                && *rms <= f64::from(cfg.wall_plane_thickness_m)
        })
        .map(|(normal, offset, _)| (normal, offset))
        .collect();
    if planes.is_empty() {
        return 0;
    }
    let limit = f64::from(cfg.wall_plane_distance_m);
    let mut marked = 0;
    for (segment, m) in segments.iter_mut().zip(moments) {
        if segment.structural {
            continue;
        }
        if planes.iter().any(|(normal, offset)| m.rms_distance(normal, *offset) <= limit) {
            segment.structural = true;
            marked += 1;
        }
    }
    marked
}

/// Marks as structure the segments off structure that rise above furniture
/// ([`SegmentConfig::tall_walls`]): vertical and flat as a wall plane, reaching above `top_m` along up,
/// at least [`SegmentConfig::wall_min_width_m`] wide. Returns how many were marked.
fn mark_tall_walls(
    segments: &mut [Segment],
    moments: &[Moments],
    up: &Vector3<f64>,
    top_at: impl Fn(f64) -> Option<f64>,
    cfg: &SegmentConfig,
) -> usize {
    let mut marked = 0;
    for (segment, m) in segments.iter_mut().zip(moments) {
        if segment.structural || segment.voxels < cfg.wall_plane_min_voxels || m.n == 0.0 {
            continue;
        }
        // The wall top of the storey the segment stands on (its mean height's).
        match top_at(up.dot(&m.mean())) {
            Some(top_m) if m.top >= top_m => {}
            _ => continue,
        }
        let Some((normal, _, rms)) = m.plane() else { continue };
        if normal.dot(up).abs() > f64::from(cfg.wall_plane_max_tilt)
            || rms > f64::from(cfg.wall_plane_thickness_m)
        {
            continue;
        }
        let along = normal.cross(up);
        if along.norm() > 0.0 && m.width_along(&along.normalize()) >= f64::from(cfg.wall_min_width_m) {
            segment.structural = true;
            marked += 1;
        }
    }
    marked
}

/// A voxel key packed in 64 bits (21 bits per axis, offset to be positive: +-1 million voxels).
fn pack(key: [i32; 3]) -> u64 {
    const OFFSET: i64 = 1 << 20;
    const MASK: u64 = (1 << 21) - 1;
    let part = |v: i32| ((i64::from(v) + OFFSET) as u64) & MASK;
    part(key[0]) << 42 | part(key[1]) << 21 | part(key[2])
}

/// Dissimilarity of two adjacent voxels.
fn edge_weight(a: &VoxelMeans, b: &VoxelMeans, cfg: &SegmentConfig) -> f32 {
    let (na, nb) = (a.normal, b.normal);
    let mut normal =
        if na == Vector3::zeros() || nb == Vector3::zeros() { 0.5 } else { (1.0 - na.dot(&nb)).max(0.0) };
    // Convex when the normals turn away from each other along the step from a to b.
    let step = b.position - a.position;
    if (nb - na).dot(&step) > 0.0 {
        normal *= cfg.convex_factor;
    }
    let colour = (a.colour - b.colour).norm() / (255.0 * 3f32.sqrt());
    normal + cfg.colour_weight * colour
}

/// Samples one view on its grid, calling `add(world point, world normal, rgb)` for every sample with
/// a valid depth that is not on the far side of a depth edge; returns the sample-to-voxel map (`add`'s results).
fn fuse_view(
    frame: &Frame,
    cfg: &SegmentConfig,
    (min_depth_m, max_depth_m): (f32, f32),
    mut add: impl FnMut(Vector3<f32>, Vector3<f32>, [f32; 3]) -> u32,
) -> ViewSamples {
    let s = cfg.pixel_stride.max(1);
    let (w, h) = (frame.depth.width(), frame.depth.height());
    let (cols, rows) = (w.div_ceil(s), h.div_ceil(s));
    let k = &frame.intrinsics;
    let rotation = frame.world_from_camera.rotation.to_rotation_matrix().matrix().cast::<f32>();
    let translation = frame.world_from_camera.translation.vector.cast::<f32>();
    let depth = frame.depth.as_slice();
    let at = |col: i64, row: i64| -> Option<f32> {
        if col < 0 || row < 0 || col >= i64::from(cols) || row >= i64::from(rows) {
            return None;
        }
        let d = depth[(row as u32 * s * w + col as u32 * s) as usize];
        (d.is_finite() && d >= min_depth_m && d <= max_depth_m).then_some(d)
    };
    let (fx, fy, cx, cy) = (k.fx as f32, k.fy as f32, k.cx as f32, k.cy as f32);
    let camera_point = |col: i64, row: i64, d: f32| {
        let (u, v) = ((col as u32 * s) as f32, (row as u32 * s) as f32);
        Vector3::new((u - cx) / fx * d, (v - cy) / fy * d, d)
    };
    let (cw, ch) = (frame.color.width(), frame.color.height());
    let mut voxel = vec![NO_VOXEL; (cols * rows) as usize];
    let mut sample_depth = vec![0f32; (cols * rows) as usize];
    for row in 0..i64::from(rows) {
        for col in 0..i64::from(cols) {
            let Some(d) = at(col, row) else { continue };
            let limit = cfg.edge_limit_m(d);
            let around = [at(col - 1, row), at(col + 1, row), at(col, row - 1), at(col, row + 1)];
            // The far side of a depth edge: the background just beside a silhouette, where mixed
            // (flying) pixels lie. The near side is the object's own silhouette and stays.
            if around.iter().flatten().any(|&n| n < d - limit) {
                continue;
            }
            let neighbours = around.map(|n| n.filter(|n| (n - d).abs() <= limit));
            let p = camera_point(col, row, d);
            let side = |a: Option<f32>, ca: i64, ra: i64, b: Option<f32>, cb: i64, rb: i64| match (a, b) {
                (Some(da), Some(db)) => Some(camera_point(cb, rb, db) - camera_point(ca, ra, da)),
                (None, Some(db)) => Some(camera_point(cb, rb, db) - p),
                (Some(da), None) => Some(p - camera_point(ca, ra, da)),
                (None, None) => None,
            };
            let du = side(neighbours[0], col - 1, row, neighbours[1], col + 1, row);
            let dv = side(neighbours[2], col, row - 1, neighbours[3], col, row + 1);
            let normal_camera = match (du, dv) {
                (Some(du), Some(dv)) => {
                    let n = du.cross(&dv);
                    let norm = n.norm();
                    if norm > 0.0 {
                        let n = n / norm;
                        // Facing the camera.
                        if n.dot(&p) > 0.0 { -n } else { n }
                    } else {
                        Vector3::zeros()
                    }
                }
                _ => Vector3::zeros(),
            };
            let (u, v) = ((col as u32 * s), (row as u32 * s));
            let (ucol, vcol) = if (cw, ch) == (w, h) {
                (u, v)
            } else {
                (
                    (u64::from(u) * u64::from(cw) / u64::from(w)) as u32,
                    (u64::from(v) * u64::from(ch) / u64::from(h)) as u32,
                )
            };
            let rgb = if ucol < cw && vcol < ch {
                let c = frame.color.get_pixel(ucol, vcol).0;
                [f32::from(c[0]), f32::from(c[1]), f32::from(c[2])]
            } else {
                [0.0; 3]
            };
            let world = rotation * p + translation;
            if !world.iter().all(|v| v.is_finite()) {
                continue;
            }
            let normal_world = rotation * normal_camera;
            let at = (row as u32 * cols + col as u32) as usize;
            voxel[at] = add(world, normal_world, rgb);
            sample_depth[at] = d;
        }
    }
    ViewSamples {
        cols,
        rows,
        voxel,
        depth: sample_depth,
        fx,
        visible: FxHashMap::default(),
        visible_support: FxHashMap::default(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Moments of a grid of points `x(u, v)` over `u, v` in `0..n` (a surface, with a small ripple).
    fn surface(n: usize, point: impl Fn(f64, f64) -> Vector3<f64>) -> Moments {
        let mut m = Moments::default();
        for i in 0..n {
            for j in 0..n {
                let (u, v) = (i as f64 / (n - 1) as f64, j as f64 / (n - 1) as f64);
                let ripple = 0.005 * ((i * 7 + j * 3) % 5) as f64 / 4.0;
                let p = point(u, v) + Vector3::new(ripple, ripple, 0.0);
                m.add(&p, p.z);
            }
        }
        m
    }

    #[test]
    fn segments_in_the_plane_of_a_structural_wall_are_structure_and_furniture_in_front_is_not() {
        let cfg = SegmentConfig::default();
        let segment = |structural: bool, m: &Moments| Segment { voxels: m.n as u32, structural };
        // A wall at x = 3 the structure model learned, and pieces of its plane it did not: the
        // wall behind a lamp, and a picture hanging on it.
        let wall = surface(20, |u, v| Vector3::new(3.0, 2.0 * u, 2.5 * v));
        let behind_lamp = surface(8, |u, v| Vector3::new(3.01, 2.5 + 0.5 * u, 1.8 * v));
        let picture = surface(6, |u, v| Vector3::new(2.98, 1.0 + 0.4 * u, 1.2 + 0.3 * v));
        // A cabinet's front 40 cm in front of the wall, its top, and the other wall of the corner
        // (its own plane, not learned).
        let cabinet_front = surface(10, |u, v| Vector3::new(2.6, 2.0 + u, 0.9 * v));
        let cabinet_top = surface(10, |u, v| Vector3::new(2.6 + 0.4 * u, 2.0 + v, 0.9));
        let other_wall = surface(10, |u, v| Vector3::new(1.0 + 2.0 * u, 3.5, 2.0 * v));
        let moments = [wall, behind_lamp, picture, cabinet_front, cabinet_top, other_wall];
        let mut segments: Vec<Segment> =
            moments.iter().enumerate().map(|(i, m)| segment(i == 0, m)).collect();
        let up = Vector3::z();
        assert_eq!(extend_wall_planes(&mut segments, &moments, &up, &cfg), 2);
        let structural: Vec<bool> = segments.iter().map(|s| s.structural).collect();
        assert_eq!(structural, [true, true, true, false, false, false]);

        // Only vertical, flat structural segments give planes: the floor does not make a rug or
        // a table top structure, and a small or curved structural piece gives none.
        let floor = surface(20, |u, v| Vector3::new(4.0 * u, 4.0 * v, 0.0));
        let table_top = surface(10, |u, v| Vector3::new(1.0 + u, 1.0 + v, 0.02));
        let bent =
            surface(20, |u, v| Vector3::new(3.0 + 0.5 * (u * std::f64::consts::PI).sin(), 2.0 * u, 2.0 * v));
        let near_bent = surface(8, |u, v| Vector3::new(3.0, 0.5 * u, 1.8 * v));
        let moments = [floor, table_top, bent, near_bent];
        let mut segments: Vec<Segment> =
            moments.iter().enumerate().map(|(i, m)| segment(i == 0 || i == 2, m)).collect();
        assert_eq!(extend_wall_planes(&mut segments, &moments, &up, &cfg), 0);
    }

    #[test]
    fn vertical_flat_segments_rising_above_furniture_and_wide_are_walls() {
        let cfg = SegmentConfig::default();
        let segment = |m: &Moments| Segment { voxels: m.n as u32, structural: false };
        // The floor at 0: walls rise above 2.1 m. A wall seen from 0.9 m (above a sofa) to 2.3 m,
        // 3 m wide; a wardrobe's front 2 m high; a door frame 2.3 m high, 10 cm wide; a wall cut
        // at 1.9 m by the view; a table top, wide but flat along up; a bent sheet reaching high.
        let wall = surface(20, |u, v| Vector3::new(3.0, 3.0 * u, 0.9 + 1.4 * v));
        let wardrobe = surface(15, |u, v| Vector3::new(2.4, 1.0 + 1.5 * u, 2.0 * v));
        let door_frame = surface(10, |u, v| Vector3::new(1.0 + 0.1 * u, 0.0, 2.3 * v));
        let low_wall = surface(12, |u, v| Vector3::new(0.0, 3.0 * u, 0.5 + 1.4 * v));
        let table_top = surface(12, |u, v| Vector3::new(1.0 + 2.0 * u, 1.0 + v, 2.2));
        let bent =
            surface(20, |u, v| Vector3::new(3.0 + 0.6 * (u * std::f64::consts::PI).sin(), 2.0 * u, 2.4 * v));
        let moments = [wall, wardrobe, door_frame, low_wall, table_top, bent];
        let mut segments: Vec<Segment> = moments.iter().map(segment).collect();
        assert_eq!(mark_tall_walls(&mut segments, &moments, &Vector3::z(), |_| Some(2.1), &cfg), 1);
        let structural: Vec<bool> = segments.iter().map(|s| s.structural).collect();
        assert_eq!(structural, [true, false, false, false, false, false]);
        // A wall the model already knows stays marked and is not counted again.
        assert_eq!(mark_tall_walls(&mut segments, &moments, &Vector3::z(), |_| Some(2.1), &cfg), 0);
        // The width of a uniform strip, 3 m.
        let w = moments[0].width_along(&Vector3::y());
        assert!((w - 3.0).abs() < 0.35, "{w}");
    }

    #[test]
    fn a_plane_fit_reports_its_normal_offset_and_thickness() {
        let m = surface(10, |u, v| Vector3::new(u, 2.0, v));
        let (normal, offset, rms) = m.plane().unwrap();
        assert!(normal.y.abs() > 0.999, "{normal:?}");
        assert!((offset / normal.y - 2.0).abs() < 0.01, "{offset}");
        assert!(rms < 0.01, "{rms}");
        assert!((m.rms_distance(&Vector3::y(), 2.0)).abs() < 0.01);
        assert!((m.rms_distance(&Vector3::y(), 2.5) - 0.5).abs() < 0.01);
        assert!(Moments::default().plane().is_none());
    }

    #[test]
    fn packed_keys_keep_their_order_and_shift_to_their_neighbours() {
        let keys = [[0, 0, 0], [-5, 7, -2], [300, -40, 12], [-1, -1, -1], [1000, 1000, -1000]];
        for k in keys {
            for d in FORWARD {
                let shift = pack(d).wrapping_sub(pack([0, 0, 0]));
                assert_eq!(
                    pack(k).wrapping_add(shift),
                    pack([k[0] + d[0], k[1] + d[1], k[2] + d[2]]),
                    "{k:?} {d:?}"
                );
                assert!(
                    pack(k) < pack([k[0] + d[0], k[1] + d[1], k[2] + d[2]]),
                    "forward offsets sort after"
                );
            }
        }
        let mut sorted = keys;
        sorted.sort();
        assert!(sorted.windows(2).all(|w| pack(w[0]) < pack(w[1])), "packing keeps the lexicographic order");
    }
}
