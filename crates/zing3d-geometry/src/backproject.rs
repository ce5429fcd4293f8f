//! Back-projection of depth images into world points, and projection of world points into images.
//!
//! For pixel `(u, v)` with depth `d` the camera-frame point is `((u - cx) / fx d, (v - cy) / fy d, d)`
//! (see [`PinholeIntrinsics`]) and the world point is `world_from_camera * point_in_camera`.

use image::RgbImage;
use nalgebra::{Matrix4, Point2, Point3};

use crate::cloud::PointCloud;
use crate::error::{GeometryError, Result};
use crate::image::{DepthImage, Mask};
use crate::intrinsics::PinholeIntrinsics;
use crate::pose::Pose;

/// Depth values accepted by back-projection, metres, inclusive.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DepthRange {
    /// Nearest accepted depth, metres.
    pub min_m: f32,
    /// Farthest accepted depth, metres.
    pub max_m: f32,
}

impl Default for DepthRange {
    /// 0.1 m to 10 m: the working range of structured-light and time-of-flight RGB-D sensors.
    fn default() -> Self {
        Self { min_m: 0.1, max_m: 10.0 }
    }
}

impl DepthRange {
    /// Checks `0 <= min <= max` and finiteness.
    pub fn validate(&self) -> Result<()> {
        if !(self.min_m.is_finite()
            && self.max_m.is_finite()
            && self.min_m >= 0.0
            && self.min_m <= self.max_m)
        {
            return Err(GeometryError::InvalidParameter(format!("bad depth range {self:?}")));
        }
        Ok(())
    }
}

/// A colour image to sample point colours from, with its own intrinsics when it differs in size from the
/// depth image (ScanNet). Colour and depth cameras are assumed registered (same extrinsics).
#[derive(Debug, Clone, Copy)]
pub struct ColorSource<'a> {
    /// The colour image.
    pub image: &'a RgbImage,
    /// Intrinsics of `image`; `None` means "same size and intrinsics as the depth image".
    pub intrinsics: Option<&'a PinholeIntrinsics>,
}

/// Options of [`back_project`] and [`integrate_depth`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BackProjectOptions {
    /// Accepted depth values.
    pub depth_range: DepthRange,
    /// Use every n-th pixel in both directions (1 = all pixels).
    pub pixel_stride: u32,
}

impl Default for BackProjectOptions {
    fn default() -> Self {
        Self { depth_range: DepthRange::default(), pixel_stride: 1 }
    }
}

/// Per-column `(u - cx) / fx` and per-row `(v - cy) / fy`, so a point costs two multiplications.
pub(crate) struct RayTable {
    pub(crate) x_over_z: Vec<f32>,
    pub(crate) y_over_z: Vec<f32>,
}

impl RayTable {
    pub(crate) fn new(k: &PinholeIntrinsics) -> Self {
        Self {
            x_over_z: (0..k.width).map(|u| ((f64::from(u) - k.cx) / k.fx) as f32).collect(),
            y_over_z: (0..k.height).map(|v| ((f64::from(v) - k.cy) / k.fy) as f32).collect(),
        }
    }
}

/// A pose as a row-major 3x4 `f32` matrix for the inner loops.
pub(crate) struct Affine32([f32; 12]);

impl Affine32 {
    pub(crate) fn new(pose: &Pose) -> Self {
        let m: Matrix4<f32> = pose.to_homogeneous().cast::<f32>();
        let mut a = [0.0; 12];
        for r in 0..3 {
            for c in 0..4 {
                a[r * 4 + c] = m[(r, c)];
            }
        }
        Self(a)
    }
    #[inline(always)]
    pub(crate) fn apply(&self, x: f32, y: f32, z: f32) -> [f32; 3] {
        let m = &self.0;
        [
            m[0] * x + m[1] * y + m[2] * z + m[3],
            m[4] * x + m[5] * y + m[6] * z + m[7],
            m[8] * x + m[9] * y + m[10] * z + m[11],
        ]
    }
}

pub(crate) fn check_inputs(
    depth: &DepthImage,
    intrinsics: &PinholeIntrinsics,
    color: Option<&ColorSource<'_>>,
    mask: Option<&Mask>,
    options: &BackProjectOptions,
) -> Result<()> {
    options.depth_range.validate()?;
    if options.pixel_stride == 0 {
        return Err(GeometryError::InvalidParameter("pixel stride must be at least 1".into()));
    }
    if depth.width() != intrinsics.width || depth.height() != intrinsics.height {
        return Err(GeometryError::SizeMismatch(format!(
            "depth image is {}x{} but its intrinsics are for {}x{}",
            depth.width(),
            depth.height(),
            intrinsics.width,
            intrinsics.height
        )));
    }
    if let Some(m) = mask
        && (m.width() != depth.width() || m.height() != depth.height())
    {
        return Err(GeometryError::SizeMismatch(format!(
            "mask is {}x{}, depth is {}x{}",
            m.width(),
            m.height(),
            depth.width(),
            depth.height()
        )));
    }
    if let Some(c) = color {
        let (w, h) = c.image.dimensions();
        match c.intrinsics {
            None if (w, h) != (depth.width(), depth.height()) => {
                return Err(GeometryError::SizeMismatch(format!(
                    "colour image is {w}x{h}, depth is {}x{}; pass the colour intrinsics",
                    depth.width(),
                    depth.height()
                )));
            }
            Some(k) if (k.width, k.height) != (w, h) => {
                return Err(GeometryError::SizeMismatch(format!(
                    "colour image is {w}x{h} but its intrinsics are for {}x{}",
                    k.width, k.height
                )));
            }
            _ => {}
        }
    }
    Ok(())
}

/// Samples the colour of the depth pixel `(u, v)` whose camera-frame point is `p`.
#[inline]
pub(crate) fn sample_color(color: &ColorSource<'_>, u: u32, v: u32, p: [f32; 3]) -> [u8; 3] {
    match color.intrinsics {
        None => color.image.get_pixel(u, v).0,
        Some(k) => {
            let cu = (k.fx as f32 * p[0] / p[2] + k.cx as f32).round();
            let cv = (k.fy as f32 * p[1] / p[2] + k.cy as f32).round();
            let cu = cu.clamp(0.0, (k.width - 1) as f32) as u32;
            let cv = cv.clamp(0.0, (k.height - 1) as f32) as u32;
            color.image.get_pixel(cu, cv).0
        }
    }
}

/// Back-projects the valid depth pixels (inside `mask`, if given) into a world-frame cloud.
///
/// Colour comes from `color` when given. Pixels whose depth is invalid or outside the range are skipped.
pub fn back_project(
    depth: &DepthImage,
    intrinsics: &PinholeIntrinsics,
    world_from_camera: &Pose,
    color: Option<&ColorSource<'_>>,
    mask: Option<&Mask>,
    options: &BackProjectOptions,
) -> Result<PointCloud> {
    check_inputs(depth, intrinsics, color, mask, options)?;
    let rays = RayTable::new(intrinsics);
    let xf = Affine32::new(world_from_camera);
    let (w, h, step) = (depth.width(), depth.height(), options.pixel_stride as usize);
    let range = options.depth_range;
    let d_all = depth.as_slice();
    let mut cloud = PointCloud::with_capacity((w as usize * h as usize) / (step * step), color.is_some());
    for v in (0..h).step_by(step) {
        let row = &d_all[v as usize * w as usize..(v as usize + 1) * w as usize];
        let yr = rays.y_over_z[v as usize];
        for u in (0..w).step_by(step) {
            let d = row[u as usize];
            if !(d >= range.min_m && d <= range.max_m && d > 0.0) {
                continue;
            }
            if let Some(m) = mask
                && !m.get(u, v)
            {
                continue;
            }
            let pc = [rays.x_over_z[u as usize] * d, yr * d, d];
            let pw = xf.apply(pc[0], pc[1], pc[2]);
            cloud.points.push(Point3::new(pw[0], pw[1], pw[2]));
            if let Some(c) = color {
                cloud.colors.push(sample_color(c, u, v, pc));
            }
        }
    }
    Ok(cloud)
}

/// Projects world points into an image: pixel positions (pixel-centre coordinates) and depths along the
/// camera's z axis; `None` for points behind the camera or outside the image.
pub fn project_points(
    points_in_world: &[Point3<f32>],
    intrinsics: &PinholeIntrinsics,
    world_from_camera: &Pose,
) -> Vec<Option<(Point2<f64>, f64)>> {
    let camera_from_world = world_from_camera.inverse();
    points_in_world
        .iter()
        .map(|p| {
            let pc = camera_from_world.transform_point(&p.cast::<f64>());
            let px = intrinsics.project(&pc)?;
            intrinsics.contains(&px).then_some((px, pc.z))
        })
        .collect()
}

/// Depth reprojection residuals between two posed depth images, a check of poses and intrinsics.
///
/// Every `pixel_stride`-th valid pixel of `a` is back-projected to the world with `world_from_a`, projected
/// into `b` with `world_from_b`, and compared with `b`'s depth at the pixel it lands on:
/// `residual = |z_in_b - depth_b(u, v)|`, metres. Pixels landing outside `b` or on invalid depth are
/// skipped. With correct poses the median residual is at the level of depth noise (millimetres); a wrong
/// axis convention makes it decimetres or more.
pub fn reprojection_residuals(
    depth_a: &DepthImage,
    intrinsics_a: &PinholeIntrinsics,
    world_from_a: &Pose,
    depth_b: &DepthImage,
    intrinsics_b: &PinholeIntrinsics,
    world_from_b: &Pose,
    pixel_stride: u32,
) -> Result<Vec<f32>> {
    let options =
        BackProjectOptions { depth_range: DepthRange { min_m: 1e-3, max_m: f32::MAX }, pixel_stride };
    let cloud = back_project(depth_a, intrinsics_a, world_from_a, None, None, &options)?;
    let projected = project_points(&cloud.points, intrinsics_b, world_from_b);
    let mut residuals = Vec::with_capacity(projected.len());
    for (px, z) in projected.into_iter().flatten() {
        let Some((u, v)) = intrinsics_b.pixel_index(&px) else { continue };
        match depth_b.get(u, v) {
            Some(d) if d > 0.0 => residuals.push((z as f32 - d).abs()),
            _ => {}
        }
    }
    Ok(residuals)
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{Translation3, UnitQuaternion};

    fn k() -> PinholeIntrinsics {
        PinholeIntrinsics::new(8, 6, 4.0, 4.0, 3.5, 2.5).unwrap()
    }

    fn flat_wall(d: f32) -> DepthImage {
        DepthImage::from_metres(8, 6, vec![d; 48]).unwrap()
    }

    #[test]
    fn identity_pose_gives_camera_points() {
        let cloud = back_project(
            &flat_wall(2.0),
            &k(),
            &Pose::identity(),
            None,
            None,
            &BackProjectOptions::default(),
        )
        .unwrap();
        assert_eq!(cloud.len(), 48);
        assert!(cloud.points.iter().all(|p| (p.z - 2.0).abs() < 1e-6));
        // Pixel (0,0): x = (0-3.5)/4*2 = -1.75, y = (0-2.5)/4*2 = -1.25.
        assert!((cloud.points[0] - Point3::new(-1.75, -1.25, 2.0)).norm() < 1e-6);
    }

    #[test]
    fn mask_range_and_stride_filter() {
        let mut depth = vec![2.0; 48];
        depth[0] = 20.0;
        depth[1] = f32::NAN;
        let depth = DepthImage::from_metres(8, 6, depth).unwrap();
        let all = back_project(&depth, &k(), &Pose::identity(), None, None, &BackProjectOptions::default())
            .unwrap();
        assert_eq!(all.len(), 46);
        let mask = Mask::from_rect(8, 6, 0, 0, 4, 2);
        let masked =
            back_project(&depth, &k(), &Pose::identity(), None, Some(&mask), &BackProjectOptions::default())
                .unwrap();
        assert_eq!(masked.len(), 6);
        let strided = back_project(
            &depth,
            &k(),
            &Pose::identity(),
            None,
            None,
            &BackProjectOptions { pixel_stride: 2, ..Default::default() },
        )
        .unwrap();
        assert_eq!(strided.len(), 11); // 4x3 samples, (0,0) out of range
        assert!(
            back_project(
                &depth,
                &k(),
                &Pose::identity(),
                None,
                Some(&Mask::new(3, 3)),
                &BackProjectOptions::default()
            )
            .is_err()
        );
    }

    #[test]
    fn projection_inverts_back_projection_under_a_pose() {
        let pose = Pose::from_parts(
            Translation3::new(1.0, -2.0, 0.5),
            UnitQuaternion::from_euler_angles(0.4, -0.3, 2.0),
        );
        let cloud =
            back_project(&flat_wall(3.0), &k(), &pose, None, None, &BackProjectOptions::default()).unwrap();
        let proj = project_points(&cloud.points, &k(), &pose);
        for (i, p) in proj.iter().enumerate() {
            let (px, z) = p.expect("every point is visible");
            assert!((px.x - (i % 8) as f64).abs() < 1e-4 && (px.y - (i / 8) as f64).abs() < 1e-4);
            assert!((z - 3.0).abs() < 1e-5);
        }
    }

    #[test]
    fn colour_with_own_intrinsics() {
        let depth = flat_wall(1.0);
        let big = k().scaled_to(16, 12).unwrap();
        let mut rgb = RgbImage::new(16, 12);
        rgb.put_pixel(15, 11, image::Rgb([9, 9, 9]));
        let color = ColorSource { image: &rgb, intrinsics: Some(&big) };
        let cloud =
            back_project(&depth, &k(), &Pose::identity(), Some(&color), None, &BackProjectOptions::default())
                .unwrap();
        assert_eq!(*cloud.colors.last().unwrap(), [9, 9, 9]);
        let wrong = ColorSource { image: &rgb, intrinsics: None };
        assert!(
            back_project(&depth, &k(), &Pose::identity(), Some(&wrong), None, &BackProjectOptions::default())
                .is_err()
        );
    }
}
