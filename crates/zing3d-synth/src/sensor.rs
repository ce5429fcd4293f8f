//! The depth sensor model: what a structured-light or time-of-flight RGB-D camera does to the exact
//! planar depth the rasterizer computes. On by default ([`SensorModel::default`]), off with
//! [`SensorModel::ideal`]. The formulas are on [`SensorModel`].
//!
//! # Implementation
//! The renderer hands over per-pixel samples ([`Samples`]); [`SensorModel::measure`] returns the
//! reported depth. Colour and instance ids are not touched: holes and flying pixels are depth only.

use crate::error::{Result, SynthError};
use crate::rng::{Rng, hash64, units4};

/// How reported depth is rounded.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum DepthQuantisation {
    /// No rounding (beyond `f32`).
    None,
    /// Millimetre steps, as a 16-bit PNG in millimetres stores.
    Millimetres,
    /// Disparity steps: inverse depth on a grid of `step_per_m` (1/m); depth steps grow as
    /// `step_per_m * z^2`.
    InverseDepth {
        /// Step of inverse depth, 1/m (0.001: 1 mm at 1 m, 9 mm at 3 m).
        step_per_m: f64,
    },
}

impl DepthQuantisation {
    /// The quantised depth of `z_m` (metres, > 0).
    #[must_use]
    pub fn apply(self, z_m: f64) -> f64 {
        match self {
            Self::None => z_m,
            // Rounding of positive values by truncation (`f64::round` is a libm call on x86-64).
            Self::Millimetres => ((z_m * 1000.0 + 0.5) as i64) as f64 / 1000.0,
            Self::InverseDepth { step_per_m } => {
                let k = ((1.0 / (step_per_m * z_m) + 0.5) as i64).max(1);
                1.0 / (step_per_m * k as f64)
            }
        }
    }
}

/// The depth sensor's error model.
///
/// Per pixel, with `z` the exact depth of the surface seen (metres) and `theta` the angle between the
/// camera ray and that surface's normal, in this order:
/// 1. **Lateral noise** (off by default): the pixel reports the depth of a neighbour displaced by a
///    normal draw of `sigma_L = lateral_base_px + lateral_angle_px * theta / (pi/2 - theta)` pixels
///    per axis (Nguyen et al. give 0.8 px and 0.035 px).
/// 2. **Holes** (depth 0): a random dropout of `dropout_prob`; on dark surfaces (linear luminance of
///    albedo times texture below `dark_luminance`) with probability `dark_hole_prob`; on glancing
///    surfaces with a probability rising linearly from 0 at `glancing_from_deg` to 1 at
///    `glancing_full_deg`. Dark and glancing holes are drawn per block of `hole_block_px` pixels, so
///    they come as blobs, as on a real sensor.
/// 3. **Mixed ("flying") pixels**: a pixel with a 4-neighbour on another surface whose depth differs by
///    more than `edge_jump_m` takes, with probability `mixed_pixel_prob`, a depth `z + t (z_n - z)`
///    between the two sides, `t` uniform in 0.15..0.85 (`z_n`: the neighbour across the largest jump).
/// 4. **Axial noise**, the Kinect model of Nguyen, Izadi & Lovell, "Modeling Kinect Sensor Noise for
///    Improved 3D Reconstruction and Tracking" (3DIMPVT 2012):
///    `sigma_z = 0.0012 + 0.0019 (z - 0.4)^2` metres, plus `0.0001 / sqrt(z) * theta^2 / (pi/2 - theta)^2`
///    where `theta > 60` degrees (the paper's range for the angle term; `theta` capped at 85 degrees).
///    The draw is a sum of three 16-bit uniforms (unit variance, bounded at 3 sigma).
/// 5. **Quantisation** ([`DepthQuantisation`]): by default Kinect-style disparity steps, i.e. inverse
///    depth on a grid of `q = 0.001 / m`: `z_q = 1 / (q round(1 / (q z)))`, steps of about `q z^2`
///    (1 mm at 1 m, 9 mm at 3 m, 25 mm at 5 m). The dataset's 16-bit PNG then rounds to millimetres.
///
/// Every draw is a hash of the pixel, a per-effect salt and a key derived from the seed and the frame
/// ([`Rng::derive`]): the same seed and frame give the same depth.
///
/// `SensorModel::default()` holds the defaults of docs/synth.md; [`SensorModel::ideal`] changes
/// nothing.
///
/// ```
/// use zing3d_synth::{DepthQuantisation, RenderConfig, SensorModel};
/// // Exact depth, as `zing3d synth --exact-depth` writes it.
/// let exact = RenderConfig { sensor: SensorModel::ideal(), ..RenderConfig::default() };
/// // The default model with millimetre steps instead of disparity steps.
/// let mm = SensorModel { quantisation: DepthQuantisation::Millimetres, ..SensorModel::default() };
/// assert!(mm.validate().is_ok() && exact.sensor.validate().is_ok());
/// // Nguyen et al. at 1 m, head-on: 1.2 mm + 1.9 mm * 0.6^2.
/// assert!((SensorModel::default().axial_sigma_m(1.0, 0.0) - 0.001_884).abs() < 1e-12);
/// ```
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SensorModel {
    /// Axial noise at the offset depth, metres (Nguyen: 0.0012).
    pub axial_base_m: f64,
    /// Growth of axial noise with the square of depth, metres per square metre (Nguyen: 0.0019).
    pub axial_quadratic_per_m: f64,
    /// Depth where axial noise is least, metres (Nguyen: 0.4).
    pub axial_offset_m: f64,
    /// Coefficient of the angle term, `m^1.5` (Nguyen: 0.0001, over `sqrt(z)`).
    pub axial_angle_coeff: f64,
    /// Incidence angle beyond which the angle term applies, degrees (Nguyen: 60).
    pub axial_angle_from_deg: f64,
    /// Lateral noise at normal incidence, pixels (Nguyen: 0.8; 0 = off).
    pub lateral_base_px: f64,
    /// Growth of lateral noise with `theta / (pi/2 - theta)`, pixels (Nguyen: 0.035).
    pub lateral_angle_px: f64,
    /// A neighbour on another surface this much nearer or farther makes a depth edge, metres.
    pub edge_jump_m: f64,
    /// Probability that a pixel at a depth edge reports a mixed depth.
    pub mixed_pixel_prob: f64,
    /// Linear luminance of albedo times texture below which a surface is dark (black is 0.07).
    pub dark_luminance: f64,
    /// Probability of a hole on a dark surface.
    pub dark_hole_prob: f64,
    /// Incidence angle where glancing holes start, degrees.
    pub glancing_from_deg: f64,
    /// Incidence angle from which every pixel is a hole, degrees.
    pub glancing_full_deg: f64,
    /// Probability of a hole anywhere.
    pub dropout_prob: f64,
    /// Side of the pixel blocks that dark and glancing holes are drawn for, pixels.
    pub hole_block_px: u32,
    /// Rounding of the reported depth.
    pub quantisation: DepthQuantisation,
}

impl Default for SensorModel {
    fn default() -> Self {
        Self {
            axial_base_m: 0.0012,
            axial_quadratic_per_m: 0.0019,
            axial_offset_m: 0.4,
            axial_angle_coeff: 0.0001,
            axial_angle_from_deg: 60.0,
            lateral_base_px: 0.0,
            lateral_angle_px: 0.0,
            edge_jump_m: 0.05,
            mixed_pixel_prob: 0.35,
            dark_luminance: 0.1,
            dark_hole_prob: 0.5,
            glancing_from_deg: 75.0,
            glancing_full_deg: 85.0,
            dropout_prob: 0.002,
            hole_block_px: 4,
            quantisation: DepthQuantisation::InverseDepth { step_per_m: 0.001 },
        }
    }
}

/// What the renderer knows of each pixel, row-major.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Samples<'a> {
    /// Image width, pixels.
    pub width: usize,
    /// Image height, pixels.
    pub height: usize,
    /// Exact planar depth, metres, 0 = none.
    pub depth_m: &'a [f32],
    /// Which surface (face) the pixel sees; equal values are one plane.
    pub surface: &'a [u32],
    /// Cosine of the angle between the camera ray and the surface normal, 0..1.
    pub incidence_cos: &'a [f32],
    /// Linear luminance of the surface's albedo times texture.
    pub luminance: &'a [f32],
}

/// Salts of the per-pixel (and per-block) draws; each gives four uniforms.
mod salt {
    /// The axial noise's three uniforms, dropout.
    pub const PIXEL: u64 = 1;
    /// Mixed pixel, mixing fraction (drawn at depth edges only).
    pub const EDGE: u64 = 2;
    /// Glancing hole, dark hole (per block).
    pub const BLOCK: u64 = 3;
    /// Lateral offsets, across and down.
    pub const LATERAL: [u64; 2] = [4, 5];
}

/// Unit-variance bell from the first three of four uniforms (bounded at 3).
fn bell(u: [f32; 4]) -> f64 {
    f64::from((u[0] + u[1] + u[2] - 1.5) * 2.0)
}

/// Largest incidence angle the noise terms see, radians (85 degrees): `theta / (pi/2 - theta)` is
/// unbounded at 90.
const THETA_CAP_RAD: f64 = 85.0 * std::f64::consts::PI / 180.0;

impl SensorModel {
    /// The ideal sensor: exact depth (still 0 beyond the renderer's range).
    #[must_use]
    pub fn ideal() -> Self {
        Self {
            axial_base_m: 0.0,
            axial_quadratic_per_m: 0.0,
            axial_angle_coeff: 0.0,
            lateral_base_px: 0.0,
            lateral_angle_px: 0.0,
            mixed_pixel_prob: 0.0,
            dark_hole_prob: 0.0,
            glancing_from_deg: 90.0,
            glancing_full_deg: 90.0,
            dropout_prob: 0.0,
            quantisation: DepthQuantisation::None,
            ..Self::default()
        }
    }

    /// Checks the ranges.
    ///
    /// # Errors
    /// [`SynthError::Config`] naming the field.
    pub fn validate(&self) -> Result<()> {
        let bad = |m: String| Err(SynthError::Config(format!("sensor model: {m}")));
        let non_negative = [
            ("axial_base_m", self.axial_base_m),
            ("axial_quadratic_per_m", self.axial_quadratic_per_m),
            ("axial_offset_m", self.axial_offset_m),
            ("axial_angle_coeff", self.axial_angle_coeff),
            ("lateral_base_px", self.lateral_base_px),
            ("lateral_angle_px", self.lateral_angle_px),
            ("edge_jump_m", self.edge_jump_m),
            ("dark_luminance", self.dark_luminance),
        ];
        for (name, v) in non_negative {
            if !(v.is_finite() && v >= 0.0) {
                return bad(format!("{name} must be finite and >= 0, not {v}"));
            }
        }
        for (name, v) in [
            ("mixed_pixel_prob", self.mixed_pixel_prob),
            ("dark_hole_prob", self.dark_hole_prob),
            ("dropout_prob", self.dropout_prob),
        ] {
            if !(0.0..=1.0).contains(&v) {
                return bad(format!("{name} must be 0 to 1, not {v}"));
            }
        }
        let (a, b) = (self.glancing_from_deg, self.glancing_full_deg);
        if !((0.0..=90.0).contains(&a) && (a..=90.0).contains(&b)) {
            return bad(format!("glancing angles must be 0 <= from <= full <= 90, not {a} and {b}"));
        }
        if !(0.0..=90.0).contains(&self.axial_angle_from_deg) {
            return bad(format!("axial_angle_from_deg must be 0 to 90, not {}", self.axial_angle_from_deg));
        }
        if self.hole_block_px == 0 {
            return bad("hole_block_px must be at least 1".into());
        }
        if let DepthQuantisation::InverseDepth { step_per_m } = self.quantisation
            && !(step_per_m.is_finite() && step_per_m > 0.0)
        {
            return bad(format!("inverse-depth step must be > 0, not {step_per_m}"));
        }
        Ok(())
    }

    /// Axial noise, metres, at depth `z_m` seen at incidence `theta_rad`.
    #[must_use]
    pub fn axial_sigma_m(&self, z_m: f64, theta_rad: f64) -> f64 {
        let mut s = self.axial_base_m + self.axial_quadratic_per_m * (z_m - self.axial_offset_m).powi(2);
        if theta_rad > self.axial_angle_from_deg.to_radians() && z_m > 0.0 {
            let t = theta_rad.min(THETA_CAP_RAD);
            s += self.axial_angle_coeff / z_m.sqrt() * (t / (std::f64::consts::FRAC_PI_2 - t)).powi(2);
        }
        s
    }

    /// The depth the sensor reports for each pixel of `s` in frame `frame` (0 = no depth).
    #[must_use]
    pub(crate) fn measure(&self, s: &Samples<'_>, seed: u64, frame: u64) -> Vec<f32> {
        let (w, h) = (s.width, s.height);
        let key = Rng::derive(seed, "depth sensor", frame).next_u64();
        let draw = |a: usize, salt: u64| units4(hash64(a as u64, salt, key));
        let block = self.hole_block_px.max(1) as usize;
        let blocks_per_row = w.div_ceil(block);
        let glancing = self.glancing_from_deg < 90.0;
        let glancing_from_rad = self.glancing_from_deg.to_radians();
        let cos_glancing_from = if glancing { glancing_from_rad.cos() } else { -1.0 };
        let cos_angle_term = self.axial_angle_from_deg.to_radians().cos();
        let lateral = self.lateral_base_px > 0.0 || self.lateral_angle_px > 0.0;
        let angle_span = (self.glancing_full_deg - self.glancing_from_deg).to_radians();
        let holes_by_block = glancing || self.dark_hole_prob > 0.0;
        let noisy =
            self.axial_base_m > 0.0 || self.axial_quadratic_per_m > 0.0 || self.axial_angle_coeff > 0.0;
        let mut out = vec![0.0f32; w * h];
        for j in 0..h {
            for i in 0..w {
                let px = j * w + i;
                let mut src = px;
                if lateral {
                    let theta = f64::from(s.incidence_cos[px]).clamp(0.0, 1.0).acos().min(THETA_CAP_RAD);
                    let sigma = self.lateral_base_px
                        + self.lateral_angle_px * theta / (std::f64::consts::FRAC_PI_2 - theta);
                    let [di, dj] = salt::LATERAL.map(|k| (sigma * bell(draw(px, k))).round() as isize);
                    let si = (i as isize + di).clamp(0, w as isize - 1) as usize;
                    let sj = (j as isize + dj).clamp(0, h as isize - 1) as usize;
                    src = sj * w + si;
                }
                let z = f64::from(s.depth_m[src]);
                if z <= 0.0 {
                    continue;
                }
                let u = draw(px, salt::PIXEL);
                if f64::from(u[3]) < self.dropout_prob {
                    continue;
                }
                let cos = f64::from(s.incidence_cos[src]);
                // Only glancing or angle-term pixels pay for the arc cosine.
                let theta = if cos < cos_glancing_from || cos < cos_angle_term {
                    cos.clamp(0.0, 1.0).acos()
                } else {
                    0.0
                };
                let dark = f64::from(s.luminance[src]) < self.dark_luminance;
                if holes_by_block && (cos < cos_glancing_from || dark) {
                    let [u_glancing, u_dark, ..] =
                        draw((j / block) * blocks_per_row + i / block, salt::BLOCK).map(f64::from);
                    let p_glancing = if cos >= cos_glancing_from {
                        0.0
                    } else if angle_span > 0.0 {
                        (theta - glancing_from_rad) / angle_span
                    } else {
                        1.0
                    };
                    if u_glancing < p_glancing || (dark && u_dark < self.dark_hole_prob) {
                        continue;
                    }
                }
                let mut z_m = z;
                // Edges are few: the edge test first, the draw only there.
                if self.mixed_pixel_prob > 0.0
                    && let Some(z_n) = edge_neighbour(s, src, self.edge_jump_m)
                {
                    let [mixed, mix_t, ..] = draw(px, salt::EDGE).map(f64::from);
                    if mixed < self.mixed_pixel_prob {
                        z_m += (0.15 + 0.7 * mix_t) * (z_n - z_m);
                    }
                }
                if noisy {
                    z_m += self.axial_sigma_m(z_m, theta) * bell(u);
                }
                if z_m > 0.0 {
                    out[px] = self.quantisation.apply(z_m) as f32;
                }
            }
        }
        out
    }
}

/// The depth across the largest jump from pixel `px` to a 4-neighbour on another surface, if that
/// jump exceeds `jump_m`.
fn edge_neighbour(s: &Samples<'_>, px: usize, jump_m: f64) -> Option<f64> {
    let (w, h) = (s.width, s.height);
    let (i, j) = (px % w, px / w);
    let z = f64::from(s.depth_m[px]);
    let mut best: Option<(f64, f64)> = None;
    let neighbours = [
        (i > 0).then(|| px - 1),
        (i + 1 < w).then(|| px + 1),
        (j > 0).then(|| px - w),
        (j + 1 < h).then(|| px + w),
    ];
    for n in neighbours.into_iter().flatten() {
        let zn = f64::from(s.depth_m[n]);
        if zn <= 0.0 || s.surface[n] == s.surface[px] {
            continue;
        }
        let jump = (zn - z).abs();
        if jump > jump_m && best.is_none_or(|(b, _)| jump > b) {
            best = Some((jump, zn));
        }
    }
    best.map(|(_, zn)| zn)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A `w` x `h` view of one plane at `z` seen head-on, of luminance `lum`.
    fn plane(w: usize, h: usize, z: f32, lum: f32) -> (Vec<f32>, Vec<u32>, Vec<f32>, Vec<f32>) {
        (vec![z; w * h], vec![1; w * h], vec![1.0; w * h], vec![lum; w * h])
    }

    fn samples<'a>(w: usize, h: usize, b: &'a (Vec<f32>, Vec<u32>, Vec<f32>, Vec<f32>)) -> Samples<'a> {
        Samples { width: w, height: h, depth_m: &b.0, surface: &b.1, incidence_cos: &b.2, luminance: &b.3 }
    }

    #[test]
    fn defaults_validate_and_bad_values_are_named() {
        SensorModel::default().validate().unwrap();
        SensorModel::ideal().validate().unwrap();
        let err = SensorModel { mixed_pixel_prob: 1.5, ..SensorModel::default() }.validate().unwrap_err();
        assert!(err.to_string().contains("mixed_pixel_prob"), "{err}");
        let err = SensorModel { glancing_from_deg: 80.0, glancing_full_deg: 70.0, ..SensorModel::default() }
            .validate()
            .unwrap_err();
        assert!(err.to_string().contains("glancing"), "{err}");
    }

    #[test]
    fn nguyen_axial_sigma_and_its_angle_term() {
        let m = SensorModel::default();
        assert!((m.axial_sigma_m(0.4, 0.0) - 0.0012).abs() < 1e-12);
        assert!((m.axial_sigma_m(3.0, 0.5) - (0.0012 + 0.0019 * 2.6 * 2.6)).abs() < 1e-12);
        // Beyond 60 degrees: + 0.0001 / sqrt(z) * theta^2 / (pi/2 - theta)^2.
        let t = 70f64.to_radians();
        let expected = 0.0012 + 0.0019 * 0.36 + 0.0001 * (t / (std::f64::consts::FRAC_PI_2 - t)).powi(2);
        assert!((m.axial_sigma_m(1.0, t) - expected).abs() < 1e-12);
    }

    #[test]
    fn inverse_depth_steps_are_about_1_mm_at_1_m_and_9_mm_at_3_m() {
        let q = DepthQuantisation::InverseDepth { step_per_m: 0.001 };
        let step = |z: f64| q.apply(z + 0.5 * 0.001 * z * z + 1e-9) - q.apply(z - 0.5 * 0.001 * z * z);
        assert!((step(1.0) - 0.001).abs() < 1e-4, "{}", step(1.0));
        assert!((step(3.0) - 0.009).abs() < 5e-4, "{}", step(3.0));
        assert!((DepthQuantisation::Millimetres.apply(1.23456) - 1.235).abs() < 1e-12);
    }

    #[test]
    fn a_bright_head_on_wall_has_almost_no_holes_and_a_dark_one_many() {
        let (w, h) = (120, 90);
        let m = SensorModel::default();
        let holes = |lum| {
            let b = plane(w, h, 2.0, lum);
            m.measure(&samples(w, h, &b), 3, 0).iter().filter(|&&d| d == 0.0).count() as f64 / (w * h) as f64
        };
        let (bright, dark) = (holes(0.6), holes(0.05));
        assert!(bright < 0.01, "bright {bright}");
        assert!((0.3..0.7).contains(&dark), "dark {dark}");
    }

    #[test]
    fn lateral_noise_moves_depth_edges_by_a_pixel_or_so_and_nothing_else() {
        let (w, h) = (60, 40);
        // Left half at 1 m, right half at 2 m.
        let mut b = plane(w, h, 1.0, 0.5);
        for px in 0..w * h {
            if px % w >= w / 2 {
                b.0[px] = 2.0;
                b.1[px] = 2;
            }
        }
        let m = SensorModel { lateral_base_px: 0.8, lateral_angle_px: 0.035, ..SensorModel::ideal() };
        let out = m.measure(&samples(w, h, &b), 1, 0);
        let mut swapped = 0;
        for (px, (&d, &e)) in out.iter().zip(&b.0).enumerate() {
            if d != e {
                let from_edge = (px % w).abs_diff(w / 2).min((px % w).abs_diff(w / 2 - 1));
                assert!(from_edge <= 3, "pixel {px} {from_edge} px from the edge took {d}");
                swapped += 1;
            }
        }
        assert!(swapped > h / 2, "{swapped}");
    }

    #[test]
    fn measure_is_seeded_by_seed_and_frame() {
        let (w, h) = (40, 30);
        let b = plane(w, h, 2.5, 0.5);
        let m = SensorModel::default();
        let s = samples(w, h, &b);
        assert_eq!(m.measure(&s, 1, 4), m.measure(&s, 1, 4));
        assert_ne!(m.measure(&s, 1, 4), m.measure(&s, 1, 5));
        assert_ne!(m.measure(&s, 1, 4), m.measure(&s, 2, 4));
    }
}
