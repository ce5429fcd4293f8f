//! Depth integrated straight into a voxel grid: back-projection fused with voxel downsampling, the
//! hot path of map building (`zing3d fuse`, object clouds). It gives the voxels of
//! [`crate::back_project`] followed by [`crate::voxel_downsample`] without materialising the
//! full-resolution cloud.

use nalgebra::Matrix4;

use crate::backproject::{BackProjectOptions, ColorSource, DepthRange, RayTable, check_inputs, sample_color};
use crate::error::Result;
use crate::image::{DepthImage, Mask, PixelRect};
use crate::intrinsics::PinholeIntrinsics;
use crate::pose::Pose;
use crate::voxel::{VOXEL_AXIS_LIMIT, VoxelGrid, pack_voxel_unchecked};

/// Back-projects a depth image straight into a voxel grid without materialising the full-resolution
/// cloud: the fused hot path of map building. Returns the number of points added.
///
/// Each row is processed in passes without data-dependent branches (they would mispredict at every voxel
/// boundary, every 3 pixels or so):
/// 1. over contiguous arrays, so it vectorises: the world point already scaled to voxel units,
///    `s = d (x_u c0 + r_v) + t` with `c0, r_v, t` precomputed from the pose, its voxel index `floor(s)`,
///    the offset inside the voxel and a validity flag (depth range, mask);
/// 2. the list of run starts (valid pixels whose left neighbour is invalid or in another voxel) with the
///    running sums of the valid pixels' offsets, colours and counts at each start;
/// 3. each run (most are several pixels: at 2 m a pixel is 3-4 mm wide) is added to its voxel as the
///    difference of two running sums, so the voxel grid is touched once per run.
pub fn integrate_depth(
    grid: &mut VoxelGrid,
    depth: &DepthImage,
    intrinsics: &PinholeIntrinsics,
    world_from_camera: &Pose,
    color: Option<&ColorSource<'_>>,
    mask: Option<&Mask>,
    options: &BackProjectOptions,
) -> Result<usize> {
    integrate_depth_within(grid, depth, intrinsics, world_from_camera, color, mask, None, options)
}

/// [`integrate_depth`] where the caller knows the mask's bounding rectangle `[x0, x1) x [y0, y1)`
/// (a grounder that grew the mask does), which spares a scan of the whole mask. A rectangle that does
/// not hold all of the mask's pixels drops those outside it.
#[allow(clippy::too_many_arguments)]
pub fn integrate_depth_within(
    grid: &mut VoxelGrid,
    depth: &DepthImage,
    intrinsics: &PinholeIntrinsics,
    world_from_camera: &Pose,
    color: Option<&ColorSource<'_>>,
    mask: Option<&Mask>,
    mask_rect: Option<PixelRect>,
    options: &BackProjectOptions,
) -> Result<usize> {
    check_inputs(depth, intrinsics, color, mask, options)?;
    if color.is_none() {
        grid.set_no_colors();
    }
    let rays = RayTable::new(intrinsics);
    let inv = grid.inv_voxel();
    // world * inv = d * (R (x, y, 1)) * inv + t * inv = d * (x * c0 + (y * c1 + c2)) + t', all scaled.
    let m: Matrix4<f32> = world_from_camera.to_homogeneous().cast::<f32>();
    let col = |c: usize| [m[(0, c)] * inv, m[(1, c)] * inv, m[(2, c)] * inv];
    let (c0, c1, c2, t) = (col(0), col(1), col(2), col(3));
    let (w, h, step) = (depth.width() as usize, depth.height() as usize, options.pixel_stride as usize);
    let range = options.depth_range;
    // When every accepted depth lands well inside the representable voxel range (the camera is within
    // ~20 km of the origin), the per-pixel range checks are skipped.
    let reach = f64::from(range.max_m) * f64::from(inv) * 3f64.sqrt() * 1.01;
    let in_range_everywhere = range.max_m.is_finite()
        && t.iter().all(|&c| f64::from(c.abs()) + reach + 2.0 < f64::from(VOXEL_LIMIT_F32));
    let d_all = depth.as_slice();
    // With a mask, only its bounding rectangle is visited (on the pixel-stride grid).
    let (x0, y0, x1, y1) = match mask {
        Some(m) => match mask_rect
            .map(|r| r.clipped_to(depth.width(), depth.height()))
            .filter(|r| !r.is_empty())
            .or_else(|| m.bounding_rect())
        {
            Some(r) => (r.x0 as usize, r.y0 as usize, r.x1 as usize, r.y1 as usize),
            None => return Ok(0),
        },
        None => (0, 0, w, h),
    };
    let align = |a: usize| a.div_ceil(step) * step;
    let columns: Vec<usize> = (align(x0)..x1).step_by(step).collect();
    let n = columns.len();
    let xr: Vec<f32> = columns.iter().map(|&u| rays.x_over_z[u]).collect();
    let mut row = RowBuffers::new(n);
    let mut sampled: Vec<f32> = Vec::with_capacity(n);
    let mut added = 0usize;
    let mut dropped = 0usize;
    for v in (align(y0)..y1).step_by(step) {
        let depth_row = &d_all[v * w..(v + 1) * w];
        let depths: &[f32] = if step == 1 {
            &depth_row[x0..x1]
        } else {
            sampled.clear();
            sampled.extend(columns.iter().map(|&u| depth_row[u]));
            &sampled
        };
        let yr = rays.y_over_z[v];
        let r = [yr * c1[0] + c2[0], yr * c1[1] + c2[1], yr * c1[2] + c2[2]];
        // Pass 1.
        dropped += if in_range_everywhere {
            row.compute::<false>(&depths[..n], &xr[..n], c0, r, t, range)
        } else {
            row.compute::<true>(&depths[..n], &xr[..n], c0, r, t, range)
        };
        if let Some(m) = mask {
            for (i, &u) in columns.iter().enumerate() {
                row.valid[i] &= u32::from(m.get(u as u32, v as u32));
            }
        }
        // Colours of the row's (sampled) pixels; zero where invalid.
        match color {
            Some(c) if c.intrinsics.is_none() && step == 1 => {
                let raw = &c.image.as_raw()[3 * (v * w + x0)..3 * (v * w + x1)];
                row.gather_rgb(raw.as_chunks::<3>().0);
            }
            Some(c) => {
                for (i, &u) in columns.iter().enumerate() {
                    let d = depth_row[u];
                    row.rgb[i] = if row.valid[i] != 0 {
                        sample_color(c, u as u32, v as u32, [xr[i] * d, yr * d, d])
                    } else {
                        [0; 3]
                    };
                }
            }
            None => {}
        }
        // Pass 2.
        row.running_sums_and_runs(color.is_some());
        // Pass 3.
        for k in 0..row.num_runs {
            let start = row.run_starts[k];
            let key = pack_voxel_unchecked(row.fx[start], row.fy[start], row.fz[start]);
            let slot = grid.slot_for(key);
            added += row.add_run(grid, slot, k);
        }
    }
    grid.count_dropped(dropped);
    Ok(added)
}

/// Per-row structure-of-arrays scratch for [`integrate_depth`].
struct RowBuffers {
    fx: Vec<i32>,
    fy: Vec<i32>,
    fz: Vec<i32>,
    ox: Vec<f32>,
    oy: Vec<f32>,
    oz: Vec<f32>,
    valid: Vec<u32>,
    rgb: Vec<[u8; 3]>,
    /// Per run k: the running sums of valid offsets, colour channels and counts before run k starts;
    /// entry `num_runs` holds the row's totals.
    sum_offset: Vec<[f32; 3]>,
    sum_rgb: Vec<[u32; 3]>,
    sum_count: Vec<u32>,
    /// Pixel indices where runs start, then `n` as a sentinel end.
    run_starts: Vec<usize>,
    num_runs: usize,
}

impl RowBuffers {
    fn new(n: usize) -> Self {
        Self {
            fx: vec![0; n],
            fy: vec![0; n],
            fz: vec![0; n],
            ox: vec![0.0; n],
            oy: vec![0.0; n],
            oz: vec![0.0; n],
            valid: vec![0; n],
            rgb: vec![[0; 3]; n],
            sum_offset: vec![[0.0; 3]; n + 1],
            sum_rgb: vec![[0; 3]; n + 1],
            sum_count: vec![0; n + 1],
            run_starts: vec![0; n + 1],
            num_runs: 0,
        }
    }

    /// Pass 1: voxel indices, in-voxel offsets and validity of one row; returns the number of in-range
    /// depths whose voxel is beyond the representable range.
    #[inline(always)]
    fn compute<const CHECK_RANGE: bool>(
        &mut self,
        depths: &[f32],
        xr: &[f32],
        c0: [f32; 3],
        r: [f32; 3],
        t: [f32; 3],
        range: DepthRange,
    ) -> usize {
        let n = depths.len();
        let (fx, fy, fz) = (&mut self.fx[..n], &mut self.fy[..n], &mut self.fz[..n]);
        let (ox, oy, oz) = (&mut self.ox[..n], &mut self.oy[..n], &mut self.oz[..n]);
        let valid = &mut self.valid[..n];
        let xr = &xr[..n];
        let mut beyond = 0u32;
        for i in 0..n {
            let d = depths[i];
            let x = xr[i];
            let sx = d * (x * c0[0] + r[0]) + t[0];
            let sy = d * (x * c0[1] + r[1]) + t[1];
            let sz = d * (x * c0[2] + r[2]) + t[2];
            let (ix, iy, iz) = if CHECK_RANGE {
                (floor_in_range(sx), floor_in_range(sy), floor_in_range(sz))
            } else {
                (floor_small(sx), floor_small(sy), floor_small(sz))
            };
            fx[i] = ix;
            fy[i] = iy;
            fz[i] = iz;
            let in_range = (d >= range.min_m) & (d <= range.max_m) & (d > 0.0);
            let packable = !CHECK_RANGE
                || ((sx.abs() < VOXEL_LIMIT_F32)
                    & (sy.abs() < VOXEL_LIMIT_F32)
                    & (sz.abs() < VOXEL_LIMIT_F32));
            let ok = in_range & packable;
            ox[i] = sx - ix as f32;
            oy[i] = sy - iy as f32;
            oz[i] = sz - iz as f32;
            valid[i] = u32::from(ok);
            beyond += u32::from(in_range & !packable);
        }
        beyond as usize
    }

    /// Copies the row's colours, zeroed where the pixel is invalid.
    #[inline(always)]
    fn gather_rgb(&mut self, rgb_row: &[[u8; 3]]) {
        let n = self.valid.len().min(rgb_row.len());
        #[allow(clippy::needless_range_loop)] // indexing the three slices in step vectorises best
        for i in 0..n {
            let keep = 0u8.wrapping_sub(self.valid[i] as u8); // 0xff or 0
            let c = rgb_row[i];
            self.rgb[i] = [c[0] & keep, c[1] & keep, c[2] & keep];
        }
    }

    /// Pass 2: runs and their sums, branch-free. Each run's start index and the running sums of valid
    /// offsets, colours and counts *before* it are written at position `runs`; that slot is rewritten at
    /// every pixel until the next run starts (so it ends up holding the sums at the run's end), keeping
    /// the scratch small enough for L1.
    #[inline(always)]
    fn running_sums_and_runs(&mut self, with_color: bool) {
        let n = self.valid.len();
        let (valid, fx, fy, fz) = (&self.valid[..n], &self.fx[..n], &self.fy[..n], &self.fz[..n]);
        let (ox, oy, oz, rgb) = (&self.ox[..n], &self.oy[..n], &self.oz[..n], &self.rgb[..n]);
        let (sum_offset, sum_rgb, sum_count) =
            (&mut self.sum_offset[..n + 1], &mut self.sum_rgb[..n + 1], &mut self.sum_count[..n + 1]);
        let run_starts = &mut self.run_starts[..n + 1];
        let (mut so, mut sc, mut sn) = ([0.0f32; 3], [0u32; 3], 0u32);
        let mut runs = 0usize;
        let mut prev_valid = 0u32;
        let mut prev_voxel = [0i32; 3];
        for i in 0..n {
            let ok = valid[i];
            let voxel = [fx[i], fy[i], fz[i]];
            let same = u32::from(voxel == prev_voxel) & prev_valid;
            let starts = ok & (1 - same);
            // Sums before pixel i: the start values of a run beginning here.
            run_starts[runs] = i;
            sum_offset[runs] = so;
            sum_rgb[runs] = sc;
            sum_count[runs] = sn;
            runs += starts as usize;
            let weight = ok as f32;
            so[0] += ox[i] * weight;
            so[1] += oy[i] * weight;
            so[2] += oz[i] * weight;
            if with_color {
                let c = rgb[i];
                sc[0] += u32::from(c[0]);
                sc[1] += u32::from(c[1]);
                sc[2] += u32::from(c[2]);
            }
            sn += ok;
            prev_valid = ok;
            prev_voxel = voxel;
        }
        run_starts[runs] = n;
        sum_offset[runs] = so;
        sum_rgb[runs] = sc;
        sum_count[runs] = sn;
        self.num_runs = runs;
    }

    /// Adds run `k` of the row to `slot`; returns how many pixels it had.
    #[inline(always)]
    fn add_run(&self, grid: &mut VoxelGrid, slot: usize, k: usize) -> usize {
        let (a, b) = (self.sum_offset[k], self.sum_offset[k + 1]);
        let (ca, cb) = (self.sum_rgb[k], self.sum_rgb[k + 1]);
        let count = self.sum_count[k + 1] - self.sum_count[k];
        grid.add_to_slot(
            slot,
            [b[0] - a[0], b[1] - a[1], b[2] - a[2]],
            [cb[0] - ca[0], cb[1] - ca[1], cb[2] - ca[2]],
            count,
        );
        count as usize
    }
}

/// Voxel coordinates representable in a key, as `f32`.
const VOXEL_LIMIT_F32: f32 = VOXEL_AXIS_LIMIT as f32;
/// `1.5 * 2^23`: adding it to a float of magnitude below `2^22` rounds it to an integer held in the low
/// mantissa bits (the classic float-to-int trick, branch-free and vectorisable without SSE4.1).
const ROUND_MAGIC: f32 = 12_582_912.0;

/// `floor(s)` as `i32` for `|s| < 2^22`, without clamping: callers guarantee the range.
#[inline(always)]
fn floor_small(s: f32) -> i32 {
    let r = s + ROUND_MAGIC;
    let rounded = (r.to_bits() as i32).wrapping_sub(ROUND_MAGIC.to_bits() as i32);
    rounded - i32::from(r - ROUND_MAGIC > s)
}

/// `floor(s)` as `i32` for `|s| < 2^20`; other inputs (including NaN) give some value in range, and callers
/// reject them separately.
#[inline(always)]
#[allow(clippy::manual_clamp)] // max/min map NaN to a bound; clamp would keep the NaN
fn floor_in_range(s: f32) -> i32 {
    let c = s.max(-VOXEL_LIMIT_F32).min(VOXEL_LIMIT_F32);
    let r = c + ROUND_MAGIC;
    let rounded = (r.to_bits() as i32).wrapping_sub(ROUND_MAGIC.to_bits() as i32);
    rounded - i32::from(r - ROUND_MAGIC > c)
}

#[cfg(test)]
mod tests {
    use super::*;
    use ::image::RgbImage;
    use nalgebra::{Translation3, UnitQuaternion};

    use crate::backproject::back_project;

    fn k() -> PinholeIntrinsics {
        PinholeIntrinsics::new(8, 6, 4.0, 4.0, 3.5, 2.5).unwrap()
    }

    #[test]
    fn fused_integration_matches_two_step() {
        let mut depth = Vec::new();
        for i in 0..48 {
            depth.push(1.0 + (i % 7) as f32 * 0.37);
        }
        let depth = DepthImage::from_metres(8, 6, depth).unwrap();
        let mut rgb = RgbImage::new(8, 6);
        for (i, px) in rgb.pixels_mut().enumerate() {
            px.0 = [(i * 5) as u8, 3, 200];
        }
        let color = ColorSource { image: &rgb, intrinsics: None };
        let pose = Pose::from_parts(
            Translation3::new(0.3, 0.1, -0.2),
            UnitQuaternion::from_euler_angles(0.1, 0.2, 0.3),
        );
        let opts = BackProjectOptions::default();
        let cloud = back_project(&depth, &k(), &pose, Some(&color), None, &opts).unwrap();
        let mut a = VoxelGrid::new(0.25).unwrap();
        a.insert_cloud(&cloud);
        let mut b = VoxelGrid::new(0.25).unwrap();
        assert_eq!(integrate_depth(&mut b, &depth, &k(), &pose, Some(&color), None, &opts).unwrap(), 48);
        let (ca, cb) = (a.to_cloud(), b.to_cloud());
        assert_eq!(ca.len(), cb.len());
        for (p, q) in ca.points.iter().zip(&cb.points) {
            assert!((p - q).norm() < 1e-5);
        }
        assert_eq!(ca.colors, cb.colors);
    }

    #[test]
    fn masked_integration_visits_only_the_mask() {
        let depth =
            DepthImage::from_metres(8, 6, (0..48).map(|i| 1.0 + (i % 5) as f32 * 0.3).collect()).unwrap();
        let pose = Pose::from_parts(
            Translation3::new(0.1, 0.2, 0.3),
            UnitQuaternion::from_euler_angles(0.3, 0.1, -0.2),
        );
        let mut mask = Mask::new(8, 6);
        for (u, v) in [(2, 1), (3, 1), (5, 4), (6, 4), (6, 5)] {
            mask.set(u, v, true);
        }
        for stride in [1, 2] {
            let opts = BackProjectOptions { pixel_stride: stride, ..Default::default() };
            let cloud = back_project(&depth, &k(), &pose, None, Some(&mask), &opts).unwrap();
            let mut a = VoxelGrid::new(0.1).unwrap();
            a.insert_cloud(&cloud);
            let mut b = VoxelGrid::new(0.1).unwrap();
            let n = integrate_depth(&mut b, &depth, &k(), &pose, None, Some(&mask), &opts).unwrap();
            assert_eq!(n, cloud.len(), "stride {stride}");
            let (ca, cb) = (a.to_cloud(), b.to_cloud());
            assert_eq!(ca.len(), cb.len());
            for (p, q) in ca.points.iter().zip(&cb.points) {
                assert!((p - q).norm() < 1e-5);
            }
        }
        let mut g = VoxelGrid::new(0.1).unwrap();
        assert_eq!(
            integrate_depth(&mut g, &depth, &k(), &pose, None, Some(&Mask::new(8, 6)), &Default::default())
                .unwrap(),
            0
        );
    }

    #[test]
    fn voxels_beyond_the_key_range_are_dropped_not_wrapped() {
        // A camera so far from the origin that part of its view lies beyond +-2^20 voxels (0.25 m voxels:
        // 262,144 m), which takes the checked path.
        let depth = DepthImage::from_metres(8, 6, vec![2.0; 48]).unwrap();
        let pose = Pose::from_parts(Translation3::new(262_143.5, 0.0, 0.0), UnitQuaternion::identity());
        let mut grid = VoxelGrid::new(0.25).unwrap();
        let kept = integrate_depth(&mut grid, &depth, &k(), &pose, None, None, &Default::default()).unwrap();
        assert!(kept > 0 && grid.dropped() > 0, "kept {kept}, dropped {}", grid.dropped());
        assert_eq!(kept + grid.dropped(), 48);
        for p in grid.to_cloud().points {
            assert!(p.x > 262_000.0 && p.x / 0.25 < 1_048_576.0, "{p:?}");
        }
        // Near the origin the fast path keeps everything.
        let mut near = VoxelGrid::new(0.25).unwrap();
        assert_eq!(
            integrate_depth(&mut near, &depth, &k(), &Pose::identity(), None, None, &Default::default())
                .unwrap(),
            48
        );
        assert_eq!(floor_small(-2.5), -3);
        assert_eq!(floor_small(3.0), 3);
    }

    #[test]
    fn branch_free_floor_matches_floor() {
        for s in [
            -3.5f32,
            -3.0,
            -2.9999,
            -0.5,
            -0.0,
            0.0,
            0.25,
            0.5,
            0.9999,
            1.0,
            1.5,
            2.5,
            1e5 + 0.5,
            -1e5 - 0.25,
            1048575.5,
        ] {
            assert_eq!(floor_in_range(s), s.floor() as i32, "{s}");
        }
    }
}
