//! Pinhole camera intrinsics.
//!
//! A point `p_camera = (x, y, z)` in OpenCV camera axes (x right, y down, z forward, metres) projects to the
//! pixel
//!
//! ```text
//! u = fx * x / z + cx
//! v = fy * y / z + cy
//! ```
//!
//! and a pixel `(u, v)` with depth `d` (the z coordinate, metres) back-projects to
//! `x = (u - cx) / fx * d`, `y = (v - cy) / fy * d`, `z = d` (Hartley & Zisserman, *Multiple View Geometry*,
//! 2nd ed., section 6.1). Pixel coordinates follow the OpenCV convention: the centre of the top-left pixel
//! is `(0, 0)`.

use nalgebra::{Matrix3, Point2, Point3};
use serde::{Deserialize, Serialize};

use crate::error::{GeometryError, Result};

/// Largest focal length accepted, in multiples of the image's larger side (pixels per pixel): 100 is
/// a field of view of about 0.6 degrees across that side, narrower than any RGB-D or robot camera.
/// Larger values are taken for corrupt calibrations.
pub const MAX_FOCAL_LENGTH_PER_SIDE: f64 = 100.0;

/// Smallest focal length accepted, as a fraction of the image side it spans (`fx` of the width, `fy`
/// of the height): 0.01 is a field of view of about 178.9 degrees, the edge of what a pinhole model
/// can describe at all.
pub const MIN_FOCAL_LENGTH_PER_SIDE: f64 = 0.01;

/// How far the principal point may lie outside the image, in image sides: `cx` in `[-W, 2W]`, `cy`
/// in `[-H, 2H]`. Off-centre crops keep it within; a principal point further out is a corrupt
/// calibration (and would put every back-projected point far to one side).
pub const PRINCIPAL_POINT_MARGIN_SIDES: f64 = 1.0;

/// Pinhole intrinsics of one image, without lens distortion.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct PinholeIntrinsics {
    /// Image width, in pixels.
    pub width: u32,
    /// Image height, in pixels.
    pub height: u32,
    /// Horizontal focal length, in pixels.
    pub fx: f64,
    /// Vertical focal length, in pixels.
    pub fy: f64,
    /// Principal point x, in pixels.
    pub cx: f64,
    /// Principal point y, in pixels.
    pub cy: f64,
}

impl PinholeIntrinsics {
    /// Creates intrinsics and checks that they describe a camera.
    pub fn new(width: u32, height: u32, fx: f64, fy: f64, cx: f64, cy: f64) -> Result<Self> {
        let k = Self { width, height, fx, fy, cx, cy };
        k.validate()?;
        Ok(k)
    }

    /// Intrinsics from a 3x3 calibration matrix `K = [[fx, s, cx], [0, fy, cy], [0, 0, 1]]`.
    ///
    /// Skew must be (numerically) zero, since the model has none.
    pub fn from_k_matrix(k: &Matrix3<f64>, width: u32, height: u32) -> Result<Self> {
        if k[(0, 1)].abs() > 1e-6 * k[(0, 0)].abs().max(1.0) {
            return Err(GeometryError::InvalidIntrinsics(format!("skew {} is not supported", k[(0, 1)])));
        }
        if (k[(2, 2)] - 1.0).abs() > 1e-9 || k[(2, 0)] != 0.0 || k[(2, 1)] != 0.0 || k[(1, 0)] != 0.0 {
            return Err(GeometryError::InvalidIntrinsics(format!(
                "not a calibration matrix (last row must be [0 0 1]): {k}"
            )));
        }
        Self::new(width, height, k[(0, 0)], k[(1, 1)], k[(0, 2)], k[(1, 2)])
    }

    /// Intrinsics with the principal point at the image centre, `cx = (W - 1) / 2`, `cy = (H - 1) / 2`:
    /// the middle of the pixel grid in this module's pixel-centre coordinates.
    pub fn centred(width: u32, height: u32, fx: f64, fy: f64) -> Result<Self> {
        let centre = |side: u32| (f64::from(side) - 1.0) / 2.0;
        Self::new(width, height, fx, fy, centre(width), centre(height))
    }

    /// Intrinsics from the image size and the horizontal field of view, with square pixels and the
    /// principal point at the image centre: `fx = fy = (W / 2) / tan(hfov / 2)`,
    /// `cx = (W - 1) / 2`, `cy = (H - 1) / 2`.
    ///
    /// The field of view spans the whole image, from the left edge of the first column (`u = -0.5` in
    /// the pixel-centre coordinates of this module) to the right edge of the last (`u = W - 0.5`);
    /// its middle, the principal point, is `(W - 1) / 2`, as in the calibrations of ICL-NUIM (319.5
    /// for 640 columns) and Replica (599.5 for 1200). This is how Habitat-sim and the ZING-3D paper
    /// define their cameras.
    ///
    /// ```
    /// use zing3d_geometry::PinholeIntrinsics;
    /// let k = PinholeIntrinsics::from_hfov(640, 480, 90f64.to_radians()).unwrap();
    /// assert!((k.fx - 320.0).abs() < 1e-9 && (k.cx - 319.5).abs() < 1e-9 && (k.cy - 239.5).abs() < 1e-9);
    /// ```
    pub fn from_hfov(width: u32, height: u32, hfov_rad: f64) -> Result<Self> {
        if !(hfov_rad > 0.0 && hfov_rad < std::f64::consts::PI) {
            return Err(GeometryError::InvalidIntrinsics(format!(
                "horizontal field of view {hfov_rad} rad must lie in (0, pi)"
            )));
        }
        let f = (f64::from(width) / 2.0) / (hfov_rad / 2.0).tan();
        Self::centred(width, height, f, f)
    }

    /// Intrinsics from what a camera description gives (a dataset manifest, a session request): `fx`
    /// (with `fy` defaulting to `fx`) or `hfov_deg`, a horizontal field of view in degrees, but not
    /// both; the principal point is the image centre where it is not given.
    ///
    /// # Errors
    /// [`GeometryError::InvalidIntrinsics`] for neither or both, `fy` with a field of view, or values
    /// that describe no camera.
    pub fn from_description(
        width: u32,
        height: u32,
        fx: Option<f64>,
        fy: Option<f64>,
        principal_point: (Option<f64>, Option<f64>),
        hfov_deg: Option<f64>,
    ) -> Result<Self> {
        let (cx, cy) = principal_point;
        match (fx, fy, cx, cy, hfov_deg) {
            (Some(fx), fy, cx, cy, None) => {
                let k = Self::centred(width, height, fx, fy.unwrap_or(fx))?;
                Self::new(width, height, k.fx, k.fy, cx.unwrap_or(k.cx), cy.unwrap_or(k.cy))
            }
            (None, None, cx, cy, Some(h)) => {
                let k = Self::from_hfov(width, height, h.to_radians())?;
                Self::new(width, height, k.fx, k.fy, cx.unwrap_or(k.cx), cy.unwrap_or(k.cy))
            }
            _ => Err(GeometryError::InvalidIntrinsics(
                "give fx (and optionally fy, cx, cy) or hfov_deg, not both".into(),
            )),
        }
    }

    /// Checks that the intrinsics describe a camera: a non-empty image, finite values, focal lengths
    /// from [`MIN_FOCAL_LENGTH_PER_SIDE`] of the side they span to [`MAX_FOCAL_LENGTH_PER_SIDE`] times
    /// the larger side, and a principal point within [`PRINCIPAL_POINT_MARGIN_SIDES`] of the image.
    pub fn validate(&self) -> Result<()> {
        let finite = [self.fx, self.fy, self.cx, self.cy].iter().all(|v| v.is_finite());
        if !finite || self.fx <= 0.0 || self.fy <= 0.0 || self.width == 0 || self.height == 0 {
            return Err(GeometryError::InvalidIntrinsics(format!("{self:?}")));
        }
        let (w, h) = (f64::from(self.width), f64::from(self.height));
        let max_f = MAX_FOCAL_LENGTH_PER_SIDE * w.max(h);
        for (name, f, side) in [("fx", self.fx, w), ("fy", self.fy, h)] {
            let min_f = MIN_FOCAL_LENGTH_PER_SIDE * side;
            if !(min_f..=max_f).contains(&f) {
                return Err(GeometryError::InvalidIntrinsics(format!(
                    "{name} = {f} px is outside {min_f} to {max_f} px ({MIN_FOCAL_LENGTH_PER_SIDE} of the image side \
                     to {MAX_FOCAL_LENGTH_PER_SIDE} times the larger side of {}x{})",
                    self.width, self.height
                )));
            }
        }
        let m = PRINCIPAL_POINT_MARGIN_SIDES;
        for (name, c, side) in [("cx", self.cx, w), ("cy", self.cy, h)] {
            let (lo, hi) = (-m * side, (1.0 + m) * side);
            if !(lo..=hi).contains(&c) {
                return Err(GeometryError::InvalidIntrinsics(format!(
                    "{name} = {c} px is outside {lo} to {hi} px (the principal point must lie within the \
                     image or at most one image side beyond it, {}x{})",
                    self.width, self.height
                )));
            }
        }
        Ok(())
    }

    /// The 3x3 calibration matrix K.
    pub fn k_matrix(&self) -> Matrix3<f64> {
        Matrix3::new(self.fx, 0.0, self.cx, 0.0, self.fy, self.cy, 0.0, 0.0, 1.0)
    }

    /// Horizontal field of view, in radians.
    pub fn hfov_rad(&self) -> f64 {
        2.0 * (f64::from(self.width) / (2.0 * self.fx)).atan()
    }

    /// Intrinsics of the same camera after the image is resized to `width` x `height`.
    ///
    /// Uses the pixel-centre convention: a pixel centre `u` maps to `(u + 0.5) * s - 0.5`, so
    /// `cx' = (cx + 0.5) * sx - 0.5` and `fx' = fx * sx`.
    pub fn scaled_to(&self, width: u32, height: u32) -> Result<Self> {
        let sx = f64::from(width) / f64::from(self.width);
        let sy = f64::from(height) / f64::from(self.height);
        Self::new(
            width,
            height,
            self.fx * sx,
            self.fy * sy,
            (self.cx + 0.5) * sx - 0.5,
            (self.cy + 0.5) * sy - 0.5,
        )
    }

    /// Projects a point in camera coordinates to a pixel; `None` behind or on the camera plane.
    #[inline]
    pub fn project(&self, point_in_camera: &Point3<f64>) -> Option<Point2<f64>> {
        if point_in_camera.z <= 0.0 {
            return None;
        }
        Some(Point2::new(
            self.fx * point_in_camera.x / point_in_camera.z + self.cx,
            self.fy * point_in_camera.y / point_in_camera.z + self.cy,
        ))
    }

    /// Back-projects pixel `(u, v)` at depth `depth_m` (z, metres) into camera coordinates.
    #[inline]
    pub fn unproject(&self, u: f64, v: f64, depth_m: f64) -> Point3<f64> {
        Point3::new((u - self.cx) / self.fx * depth_m, (v - self.cy) / self.fy * depth_m, depth_m)
    }

    /// Whether a (continuous) pixel position lies inside the image, using pixel-centre coordinates.
    #[inline]
    pub fn contains(&self, pixel: &Point2<f64>) -> bool {
        pixel.x >= -0.5
            && pixel.y >= -0.5
            && pixel.x < f64::from(self.width) - 0.5
            && pixel.y < f64::from(self.height) - 0.5
    }

    /// Index of the pixel containing `pixel` (rounded to the nearest centre), if inside the image.
    #[inline]
    pub fn pixel_index(&self, pixel: &Point2<f64>) -> Option<(u32, u32)> {
        if !self.contains(pixel) {
            return None;
        }
        Some((pixel.x.round().max(0.0) as u32, pixel.y.round().max(0.0) as u32))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_camera_description_gives_fx_or_a_field_of_view() {
        let k = PinholeIntrinsics::from_description(640, 480, Some(525.0), None, (None, None), None).unwrap();
        assert_eq!((k.fx, k.fy, k.cx, k.cy), (525.0, 525.0, 319.5, 239.5));
        let k = PinholeIntrinsics::from_description(
            640,
            480,
            Some(500.0),
            Some(510.0),
            (Some(300.0), None),
            None,
        )
        .unwrap();
        assert_eq!((k.fx, k.fy, k.cx, k.cy), (500.0, 510.0, 300.0, 239.5));
        let h = PinholeIntrinsics::from_description(640, 480, None, None, (None, None), Some(90.0)).unwrap();
        assert!((h.fx - 320.0).abs() < 1e-9);
        for bad in [
            PinholeIntrinsics::from_description(640, 480, None, None, (None, None), None),
            PinholeIntrinsics::from_description(640, 480, Some(500.0), None, (None, None), Some(90.0)),
            PinholeIntrinsics::from_description(640, 480, None, Some(500.0), (None, None), Some(90.0)),
            PinholeIntrinsics::from_description(640, 480, Some(f64::NAN), None, (None, None), None),
        ] {
            assert!(matches!(bad, Err(GeometryError::InvalidIntrinsics(_))), "{bad:?}");
        }
    }

    #[test]
    fn absurd_but_finite_intrinsics_are_refused() {
        for (fx, fy, cx, cy) in [
            (525.0, 525.0, 1e308, 239.5),
            (525.0, 525.0, 319.5, -1e308),
            (525.0, 525.0, -641.0, 239.5),
            (525.0, 525.0, 319.5, 961.0),
            (1e308, 525.0, 319.5, 239.5),
            (525.0, 64_001.0, 319.5, 239.5),
            (1e-300, 525.0, 319.5, 239.5),
        ] {
            let err = PinholeIntrinsics::new(640, 480, fx, fy, cx, cy).unwrap_err().to_string();
            assert!(err.contains("outside"), "{fx} {fy} {cx} {cy}: {err}");
        }
        // The edges of the documented ranges are accepted.
        for (fx, fy, cx, cy) in [(64_000.0, 4.8, -640.0, 960.0), (6.4, 64_000.0, 1280.0, -480.0)] {
            assert!(PinholeIntrinsics::new(640, 480, fx, fy, cx, cy).is_ok(), "{fx} {fy} {cx} {cy}");
        }
    }
    use proptest::prelude::*;

    fn kinect() -> PinholeIntrinsics {
        PinholeIntrinsics::new(640, 480, 585.0, 585.0, 320.0, 240.0).unwrap()
    }

    #[test]
    fn k_matrix_round_trip() {
        let k = kinect();
        assert_eq!(PinholeIntrinsics::from_k_matrix(&k.k_matrix(), 640, 480).unwrap(), k);
    }

    #[test]
    fn rejects_bad_values() {
        assert!(PinholeIntrinsics::new(640, 480, 0.0, 1.0, 1.0, 1.0).is_err());
        assert!(PinholeIntrinsics::new(640, 480, f64::NAN, 1.0, 1.0, 1.0).is_err());
        assert!(PinholeIntrinsics::new(0, 480, 1.0, 1.0, 1.0, 1.0).is_err());
        assert!(PinholeIntrinsics::from_hfov(640, 480, 0.0).is_err());
        let skewed = Matrix3::new(500.0, 3.0, 320.0, 0.0, 500.0, 240.0, 0.0, 0.0, 1.0);
        assert!(PinholeIntrinsics::from_k_matrix(&skewed, 640, 480).is_err());
    }

    #[test]
    fn hfov_matches_paper_formula() {
        let k = PinholeIntrinsics::from_hfov(1200, 680, 1.5).unwrap();
        assert!((k.fx - 600.0 / 0.75f64.tan()).abs() < 1e-9);
        assert!((k.hfov_rad() - 1.5).abs() < 1e-12);
    }

    #[test]
    fn the_field_of_view_spans_the_image_edges_symmetrically() {
        let hfov = 70f64.to_radians();
        for (w, h) in [(640, 480), (641, 481), (1, 1)] {
            let k = PinholeIntrinsics::from_hfov(w, h, hfov).unwrap();
            // The left edge of the first column and the right edge of the last are at +-hfov/2.
            let angle = |u: f64| ((u - k.cx) / k.fx).atan();
            assert!((angle(-0.5) + hfov / 2.0).abs() < 1e-12, "{w}x{h}");
            assert!((angle(f64::from(w) - 0.5) - hfov / 2.0).abs() < 1e-12, "{w}x{h}");
            // The optical axis lands on the middle of the pixel grid.
            let centre = k.project(&Point3::new(0.0, 0.0, 2.0)).unwrap();
            assert!((centre.x - (f64::from(w) - 1.0) / 2.0).abs() < 1e-12);
            assert!((centre.y - (f64::from(h) - 1.0) / 2.0).abs() < 1e-12);
        }
    }

    #[test]
    fn scaling_halves_focal_and_maps_pixel_centres() {
        let k = kinect().scaled_to(320, 240).unwrap();
        assert_eq!(k.fx, 292.5);
        assert_eq!(k.cx, 159.75);
        // A ray through original pixel (100.5, 50.5) goes through the resized pixel ((100.5+0.5)/2-0.5, ...).
        let p = kinect().unproject(100.5, 50.5, 2.0);
        let q = k.project(&p).unwrap();
        assert!((q.x - 50.0).abs() < 1e-9 && (q.y - 25.0).abs() < 1e-9);
    }

    proptest! {
        #[test]
        fn project_inverts_unproject(u in -0.5f64..639.0, v in -0.5f64..479.0, d in 0.1f64..20.0) {
            let k = kinect();
            let p = k.unproject(u, v, d);
            let q = k.project(&p).unwrap();
            prop_assert!((q.x - u).abs() < 1e-9 && (q.y - v).abs() < 1e-9);
            prop_assert!((p.z - d).abs() < 1e-12);
        }
    }
}
