//! Voxel-grid downsampling.
//!
//! Points are binned into cubes of side `voxel_m`; each occupied voxel yields one point at the mean of its
//! points, with the mean colour (the semantics of Open3D's `voxel_down_sample`). Voxel `(i, j, k)` covers
//! `[i, i+1) x [j, j+1) x [k, k+1)` voxel units. Output order is the order in which voxels were first hit,
//! so results are deterministic for a given input order.
//!
//! Implementation: voxels are grouped in blocks of 8 x 8 x 8 (the layout of voxblox/nvblox). An
//! open-addressing hash table maps a block to a dense array of 512 slot numbers, and a slot holds the sums
//! of its points' offsets from the voxel's corner (in voxel units, so `f32` sums stay exact to ~1e-7 of a
//! voxel even for thousands of points), their colours and count. Neighbouring voxels share a block, so a
//! surface sweep touches few cache lines and rarely hashes (the last block is remembered).

use nalgebra::Point3;

use crate::cloud::PointCloud;
use crate::error::{GeometryError, Result};

/// Voxel indices are packed into 21 bits per axis: about +-1e6 voxels, +-20 km at 2 cm.
const AXIS_BITS: u32 = 21;
const AXIS_MASK: i64 = (1 << AXIS_BITS) - 1;
const AXIS_LIMIT: i64 = 1 << (AXIS_BITS - 1);
const EMPTY: u64 = u64::MAX;
/// Voxels per block side (log2).
const BLOCK_BITS: u32 = 3;
const BLOCK_VOLUME: usize = 1 << (3 * BLOCK_BITS);
const BLOCK_LOCAL: u64 = (1 << BLOCK_BITS) - 1;
/// The key bits that select a voxel inside its block (the low bits of each axis field).
const LOCAL_MASK: u64 = BLOCK_LOCAL | (BLOCK_LOCAL << AXIS_BITS) | (BLOCK_LOCAL << (2 * AXIS_BITS));
const NO_SLOT: u32 = u32::MAX;

/// Voxel indices must lie in `[-VOXEL_AXIS_LIMIT, VOXEL_AXIS_LIMIT)` on every axis.
#[cfg(feature = "rgbd")] // used by depth integration only
pub(crate) const VOXEL_AXIS_LIMIT: i32 = 1 << (AXIS_BITS - 1);

/// Packs a voxel index known to be in range into one `u64` key.
#[cfg(feature = "rgbd")] // used by depth integration only
#[inline(always)]
pub(crate) fn pack_voxel_unchecked(i: i32, j: i32, k: i32) -> u64 {
    ((((i as i64) & AXIS_MASK) as u64) << (2 * AXIS_BITS))
        | ((((j as i64) & AXIS_MASK) as u64) << AXIS_BITS)
        | (((k as i64) & AXIS_MASK) as u64)
}

/// Packs a voxel index into one `u64` key; `None` if outside the representable range.
#[inline]
pub(crate) fn pack_voxel(i: i64, j: i64, k: i64) -> Option<u64> {
    if !(-AXIS_LIMIT..AXIS_LIMIT).contains(&i)
        || !(-AXIS_LIMIT..AXIS_LIMIT).contains(&j)
        || !(-AXIS_LIMIT..AXIS_LIMIT).contains(&k)
    {
        return None;
    }
    Some(
        (((i & AXIS_MASK) as u64) << (2 * AXIS_BITS))
            | (((j & AXIS_MASK) as u64) << AXIS_BITS)
            | ((k & AXIS_MASK) as u64),
    )
}

#[inline]
fn unpack_axis(bits: u64) -> i64 {
    let v = (bits as i64) & AXIS_MASK;
    if v >= AXIS_LIMIT { v - (1 << AXIS_BITS) } else { v }
}

/// Inverse of [`pack_voxel`].
#[inline]
pub(crate) fn unpack_voxel(key: u64) -> (i64, i64, i64) {
    (unpack_axis(key >> (2 * AXIS_BITS)), unpack_axis(key >> AXIS_BITS), unpack_axis(key))
}

#[inline]
fn hash_key(key: u64) -> u64 {
    let m = u128::from(key).wrapping_mul(0x9E37_79B9_7F4A_7C15_F39C_C060_5CED_C835);
    (m as u64) ^ ((m >> 64) as u64)
}

#[derive(Debug, Clone, Copy, Default)]
struct Accumulator {
    offset_sum: [f32; 3],
    color_sum: [u32; 3],
    count: u32,
}

/// An accumulating voxel grid: insert points (from many frames), then read one point per voxel.
#[derive(Debug, Clone)]
pub struct VoxelGrid {
    voxel_m: f32,
    inv_voxel: f32,
    /// Open-addressing table: block key (voxel key with the in-block bits cleared) -> block number.
    block_keys: Vec<u64>,
    block_ids: Vec<u32>,
    num_blocks: usize,
    /// `BLOCK_VOLUME` slot numbers per block, `NO_SLOT` where the voxel is empty.
    block_slots: Vec<u32>,
    last_block: (u64, usize),
    accumulators: Vec<Accumulator>,
    voxel_keys: Vec<u64>,
    with_colors: bool,
    dropped: usize,
}

impl VoxelGrid {
    /// A grid of cubes of side `voxel_m` metres.
    pub fn new(voxel_m: f32) -> Result<Self> {
        if !(voxel_m.is_finite() && voxel_m > 0.0) {
            return Err(GeometryError::InvalidParameter(format!("voxel size {voxel_m} m must be positive")));
        }
        let capacity = 1 << 8;
        Ok(Self {
            voxel_m,
            inv_voxel: 1.0 / voxel_m,
            block_keys: vec![EMPTY; capacity],
            block_ids: vec![0; capacity],
            num_blocks: 0,
            block_slots: Vec::new(),
            last_block: (EMPTY, 0),
            accumulators: Vec::new(),
            voxel_keys: Vec::new(),
            with_colors: true,
            dropped: 0,
        })
    }

    /// Voxel side, metres.
    pub fn voxel_m(&self) -> f32 {
        self.voxel_m
    }

    /// Number of occupied voxels.
    pub fn len(&self) -> usize {
        self.accumulators.len()
    }

    /// Whether no voxel is occupied.
    pub fn is_empty(&self) -> bool {
        self.accumulators.is_empty()
    }

    /// Points rejected as non-finite or outside the representable range.
    pub fn dropped(&self) -> usize {
        self.dropped
    }

    /// Removes all points, keeping the allocation.
    pub fn clear(&mut self) {
        self.block_keys.fill(EMPTY);
        self.num_blocks = 0;
        self.block_slots.clear();
        self.last_block = (EMPTY, 0);
        self.accumulators.clear();
        self.voxel_keys.clear();
        self.with_colors = true;
        self.dropped = 0;
    }

    /// Adds a point without colour (the grid's output then has no colour).
    #[inline]
    pub fn insert(&mut self, p: Point3<f32>) {
        self.with_colors = false;
        self.insert_colored(p, [0, 0, 0]);
    }

    /// Adds a coloured point.
    #[inline]
    pub fn insert_colored(&mut self, p: Point3<f32>, rgb: [u8; 3]) {
        let (sx, sy, sz) = (p.x * self.inv_voxel, p.y * self.inv_voxel, p.z * self.inv_voxel);
        let (fx, fy, fz) = (sx.floor(), sy.floor(), sz.floor());
        let Some(key) = (if fx.is_finite() && fy.is_finite() && fz.is_finite() {
            pack_voxel(fx as i64, fy as i64, fz as i64)
        } else {
            None
        }) else {
            self.dropped += 1;
            return;
        };
        let slot = self.slot_for(key);
        let acc = &mut self.accumulators[slot];
        acc.offset_sum[0] += sx - fx;
        acc.offset_sum[1] += sy - fy;
        acc.offset_sum[2] += sz - fz;
        acc.color_sum[0] += u32::from(rgb[0]);
        acc.color_sum[1] += u32::from(rgb[1]);
        acc.color_sum[2] += u32::from(rgb[2]);
        acc.count += 1;
    }

    /// Adds every point of a cloud.
    pub fn insert_cloud(&mut self, cloud: &PointCloud) {
        if cloud.has_colors() {
            for (p, c) in cloud.points.iter().zip(&cloud.colors) {
                self.insert_colored(*p, *c);
            }
        } else {
            for p in &cloud.points {
                self.insert(*p);
            }
        }
    }

    /// Adds a run of `count` points that fall in one voxel, given their summed offsets (voxel units).
    #[inline(always)]
    pub(crate) fn add_run(&mut self, key: u64, offset_sum: [f32; 3], color_sum: [u32; 3], count: u32) {
        let slot = self.slot_for(key);
        let acc = &mut self.accumulators[slot];
        for a in 0..3 {
            acc.offset_sum[a] += offset_sum[a];
            acc.color_sum[a] += color_sum[a];
        }
        acc.count += count;
    }

    /// Adds a run of points to an existing slot (from [`Self::slot_for`]).
    #[inline(always)]
    #[cfg(feature = "rgbd")] // used by depth integration only
    pub(crate) fn add_to_slot(&mut self, slot: usize, offset_sum: [f32; 3], color_sum: [u32; 3], count: u32) {
        let acc = &mut self.accumulators[slot];
        for a in 0..3 {
            acc.offset_sum[a] += offset_sum[a];
            acc.color_sum[a] += color_sum[a];
        }
        acc.count += count;
    }

    #[cfg(feature = "rgbd")] // used by depth integration only
    pub(crate) fn inv_voxel(&self) -> f32 {
        self.inv_voxel
    }

    #[cfg(feature = "rgbd")] // used by depth integration only
    pub(crate) fn set_no_colors(&mut self) {
        self.with_colors = false;
    }

    #[cfg(feature = "rgbd")] // used by depth integration only
    pub(crate) fn count_dropped(&mut self, n: usize) {
        self.dropped += n;
    }

    /// Merges another grid of the same voxel size into this one.
    pub fn merge(&mut self, other: &VoxelGrid) -> Result<()> {
        if (other.voxel_m - self.voxel_m).abs() > f32::EPSILON * self.voxel_m {
            return Err(GeometryError::InvalidParameter(format!(
                "cannot merge a {} m grid into a {} m grid",
                other.voxel_m, self.voxel_m
            )));
        }
        self.with_colors &= other.with_colors;
        self.dropped += other.dropped;
        for (key, acc) in other.voxel_keys.iter().zip(&other.accumulators) {
            self.add_run(*key, acc.offset_sum, acc.color_sum, acc.count);
        }
        Ok(())
    }

    /// The slot of voxel `key`, created empty if new.
    #[inline(always)]
    pub(crate) fn slot_for(&mut self, key: u64) -> usize {
        let block_key = key & !LOCAL_MASK;
        let block =
            if self.last_block.0 == block_key { self.last_block.1 } else { self.block_for(block_key) };
        let local = ((key & BLOCK_LOCAL)
            | (((key >> AXIS_BITS) & BLOCK_LOCAL) << BLOCK_BITS)
            | (((key >> (2 * AXIS_BITS)) & BLOCK_LOCAL) << (2 * BLOCK_BITS))) as usize;
        let cell = block * BLOCK_VOLUME + local;
        let slot = self.block_slots[cell];
        if slot != NO_SLOT {
            return slot as usize;
        }
        let slot = self.accumulators.len();
        self.block_slots[cell] = slot as u32;
        self.accumulators.push(Accumulator::default());
        self.voxel_keys.push(key);
        slot
    }

    /// The block number of `block_key`, allocating the block if new.
    #[inline]
    fn block_for(&mut self, block_key: u64) -> usize {
        let mask = self.block_keys.len() - 1;
        let mut i = (hash_key(block_key) as usize) & mask;
        loop {
            let k = self.block_keys[i];
            if k == block_key {
                let b = self.block_ids[i] as usize;
                self.last_block = (block_key, b);
                return b;
            }
            if k == EMPTY {
                let b = self.num_blocks;
                self.block_keys[i] = block_key;
                self.block_ids[i] = b as u32;
                self.num_blocks += 1;
                self.block_slots.resize(self.num_blocks * BLOCK_VOLUME, NO_SLOT);
                if self.num_blocks * 2 > self.block_keys.len() {
                    self.grow();
                }
                self.last_block = (block_key, b);
                return b;
            }
            i = (i + 1) & mask;
        }
    }

    #[cold]
    #[inline(never)]
    fn grow(&mut self) {
        let capacity = self.block_keys.len() * 2;
        let old_keys = std::mem::replace(&mut self.block_keys, vec![EMPTY; capacity]);
        let old_ids = std::mem::replace(&mut self.block_ids, vec![0; capacity]);
        let mask = capacity - 1;
        for (key, id) in old_keys.into_iter().zip(old_ids).filter(|(k, _)| *k != EMPTY) {
            let mut i = (hash_key(key) as usize) & mask;
            while self.block_keys[i] != EMPTY {
                i = (i + 1) & mask;
            }
            self.block_keys[i] = key;
            self.block_ids[i] = id;
        }
    }

    /// One point per occupied voxel (the mean of its points), with mean colour if every input had colour.
    pub fn to_cloud(&self) -> PointCloud {
        let mut out = PointCloud::with_capacity(self.len(), self.with_colors);
        for (key, acc) in self.voxel_keys.iter().zip(&self.accumulators) {
            let (i, j, k) = unpack_voxel(*key);
            let n = acc.count as f32;
            out.points.push(Point3::new(
                (i as f32 + acc.offset_sum[0] / n) * self.voxel_m,
                (j as f32 + acc.offset_sum[1] / n) * self.voxel_m,
                (k as f32 + acc.offset_sum[2] / n) * self.voxel_m,
            ));
            if self.with_colors {
                let n = acc.count;
                out.colors.push([
                    ((acc.color_sum[0] + n / 2) / n) as u8,
                    ((acc.color_sum[1] + n / 2) / n) as u8,
                    ((acc.color_sum[2] + n / 2) / n) as u8,
                ]);
            }
        }
        out
    }

    /// Point count per occupied voxel, in output order.
    pub fn counts(&self) -> Vec<u32> {
        self.accumulators.iter().map(|a| a.count).collect()
    }
}

/// Downsamples a cloud to one point per `voxel_m` cube.
///
/// ```
/// use nalgebra::Point3;
/// use zing3d_geometry::{voxel_downsample, PointCloud};
/// let cloud = PointCloud::from_points(vec![Point3::new(0.01, 0.0, 0.0), Point3::new(0.03, 0.0, 0.0), Point3::new(0.5, 0.0, 0.0)]);
/// let down = voxel_downsample(&cloud, 0.1).unwrap();
/// assert_eq!(down.len(), 2);
/// assert!((down.points[0].x - 0.02).abs() < 1e-6);
/// ```
pub fn voxel_downsample(cloud: &PointCloud, voxel_m: f32) -> Result<PointCloud> {
    let mut grid = VoxelGrid::new(voxel_m)?;
    grid.insert_cloud(cloud);
    Ok(grid.to_cloud())
}

/// Each coarsening step of [`voxel_downsample_capped`] grows the voxel by this factor.
const COARSENING_FACTOR: f32 = 1.25;
/// Steps before [`voxel_downsample_capped`] falls back to striding (1.25^40 is about 7,500x the voxel).
const MAX_COARSENING_STEPS: usize = 40;

/// A cloud voxel-downsampled at `voxel_m`, coarsened (the voxel grown by 1.25 at a time) until it has at
/// most `max_points` points: a bounded cloud for an object that keeps being seen. Non-finite points are
/// dropped; degenerate inputs fall back to evenly strided finite points.
pub fn voxel_downsample_capped(cloud: &PointCloud, voxel_m: f32, max_points: usize) -> PointCloud {
    if cloud.is_empty() {
        return PointCloud::new();
    }
    let mut voxel = voxel_m;
    for _ in 0..MAX_COARSENING_STEPS {
        let Ok(down) = voxel_downsample(cloud, voxel) else { break };
        if down.len() <= max_points {
            return down;
        }
        voxel *= COARSENING_FACTOR;
    }
    let finite: Vec<usize> =
        (0..cloud.len()).filter(|&i| cloud.points[i].iter().all(|v| v.is_finite())).collect();
    let n = finite.len().min(max_points);
    let picked: Vec<usize> = (0..n).map(|k| finite[k * finite.len() / n]).collect();
    cloud.select(&picked)
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;
    use std::collections::HashMap;

    #[test]
    fn pack_round_trip_negative() {
        for (i, j, k) in [(0, 0, 0), (-1, 5, -7), (AXIS_LIMIT - 1, -AXIS_LIMIT, 3)] {
            assert_eq!(unpack_voxel(pack_voxel(i, j, k).unwrap()), (i, j, k));
        }
        assert!(pack_voxel(AXIS_LIMIT, 0, 0).is_none());
    }

    #[test]
    fn colours_average_and_nan_dropped() {
        let mut g = VoxelGrid::new(1.0).unwrap();
        g.insert_colored(Point3::new(0.1, 0.1, 0.1), [0, 100, 255]);
        g.insert_colored(Point3::new(0.3, 0.5, 0.9), [10, 101, 255]);
        g.insert_colored(Point3::new(f32::NAN, 0.0, 0.0), [0, 0, 0]);
        let c = g.to_cloud();
        assert_eq!(c.len(), 1);
        assert_eq!(c.colors[0], [5, 101, 255]);
        assert_eq!(g.dropped(), 1);
        assert!((c.points[0] - Point3::new(0.2, 0.3, 0.5)).norm() < 1e-6);
    }

    #[test]
    fn grows_past_initial_capacity_and_merges() {
        let mut a = VoxelGrid::new(0.01).unwrap();
        let mut b = VoxelGrid::new(0.01).unwrap();
        for i in 0..20_000 {
            let p = Point3::new((i % 100) as f32 * 0.01 + 0.005, (i / 100) as f32 * 0.01 + 0.005, -0.005);
            if i % 2 == 0 { a.insert(p) } else { b.insert(p) }
        }
        a.merge(&b).unwrap();
        assert_eq!(a.len(), 20_000);
        assert!(a.merge(&VoxelGrid::new(0.02).unwrap()).is_err());
    }

    proptest! {
        #[test]
        fn matches_reference_binning(pts in proptest::collection::vec((-5.0f32..5.0, -5.0f32..5.0, -5.0f32..5.0), 1..300), voxel in 0.05f32..1.0) {
            let cloud = PointCloud::from_points(pts.iter().map(|&(x, y, z)| Point3::new(x, y, z)).collect());
            let down = voxel_downsample(&cloud, voxel).unwrap();
            // Reference: bins of floor(p / voxel) (as p * (1 / voxel), the grid's arithmetic), in order of
            // first hit, with f64 means.
            let inv = 1.0 / voxel;
            let mut index: HashMap<(i64, i64, i64), usize> = HashMap::new();
            let mut sums: Vec<(f64, f64, f64, usize)> = Vec::new();
            for p in &cloud.points {
                let key = ((p.x * inv).floor() as i64, (p.y * inv).floor() as i64, (p.z * inv).floor() as i64);
                let slot = *index.entry(key).or_insert_with(|| { sums.push((0.0, 0.0, 0.0, 0)); sums.len() - 1 });
                let e = &mut sums[slot];
                e.0 += f64::from(p.x); e.1 += f64::from(p.y); e.2 += f64::from(p.z); e.3 += 1;
            }
            prop_assert_eq!(down.len(), sums.len());
            for (p, &(sx, sy, sz, n)) in down.points.iter().zip(&sums) {
                let n = n as f64;
                prop_assert!((f64::from(p.x) - sx / n).abs() < 1e-4 && (f64::from(p.y) - sy / n).abs() < 1e-4 && (f64::from(p.z) - sz / n).abs() < 1e-4);
            }
        }
    }
}
