//! Depth images and pixel masks.

use crate::error::{GeometryError, Result};

/// A depth image in metres (the z coordinate in the camera frame, not the ray length).
///
/// Invalid pixels are stored as `0.0`; constructors map every non-finite or non-positive value to `0.0`,
/// so consumers test validity with `d > 0.0` only.
#[derive(Debug, Clone, PartialEq)]
pub struct DepthImage {
    width: u32,
    height: u32,
    depth_m: Vec<f32>,
}

impl DepthImage {
    /// Wraps row-major metres; non-finite and non-positive values become invalid (`0.0`).
    pub fn from_metres(width: u32, height: u32, mut depth_m: Vec<f32>) -> Result<Self> {
        check_len(width, height, depth_m.len(), "depth")?;
        for d in &mut depth_m {
            if !(d.is_finite() && *d > 0.0) {
                *d = 0.0;
            }
        }
        Ok(Self { width, height, depth_m })
    }

    /// Converts raw integer depth (e.g. a 16-bit PNG) to metres: `metres = raw / units_per_metre`.
    ///
    /// `0` is always invalid; `invalid_raw` names one more sentinel (65535 in 7-Scenes).
    pub fn from_raw_u16(
        width: u32,
        height: u32,
        raw: &[u16],
        units_per_metre: f32,
        invalid_raw: Option<u16>,
    ) -> Result<Self> {
        check_len(width, height, raw.len(), "depth")?;
        if !(units_per_metre.is_finite() && units_per_metre > 0.0) {
            return Err(GeometryError::InvalidParameter(format!(
                "depth scale {units_per_metre} units per metre must be positive"
            )));
        }
        let scale = 1.0 / units_per_metre;
        let sentinel = invalid_raw.unwrap_or(0);
        let depth_m =
            raw.iter().map(|&r| if r == 0 || r == sentinel { 0.0 } else { f32::from(r) * scale }).collect();
        Ok(Self { width, height, depth_m })
    }

    /// Width, in pixels.
    pub fn width(&self) -> u32 {
        self.width
    }
    /// Height, in pixels.
    pub fn height(&self) -> u32 {
        self.height
    }
    /// Row-major depth in metres; `0.0` marks an invalid pixel.
    pub fn as_slice(&self) -> &[f32] {
        &self.depth_m
    }
    /// The row-major metres, taking the image apart (to reuse its buffer).
    pub fn into_metres(self) -> Vec<f32> {
        self.depth_m
    }
    /// Depth at pixel `(u, v)` in metres (`0.0` if invalid); `None` outside the image.
    #[inline]
    pub fn get(&self, u: u32, v: u32) -> Option<f32> {
        if u >= self.width || v >= self.height {
            return None;
        }
        Some(self.depth_m[(v as usize) * (self.width as usize) + u as usize])
    }

    /// Statistics over valid pixels: fraction valid, minimum and maximum depth.
    pub fn stats(&self) -> DepthStats {
        let mut valid = 0usize;
        let (mut min_m, mut max_m) = (f32::INFINITY, 0.0f32);
        for &d in &self.depth_m {
            if d > 0.0 {
                valid += 1;
                min_m = min_m.min(d);
                max_m = max_m.max(d);
            }
        }
        DepthStats {
            valid_fraction: valid as f64 / self.depth_m.len().max(1) as f64,
            min_m: if valid > 0 { min_m } else { 0.0 },
            max_m,
        }
    }
}

/// Summary of a depth image's valid pixels.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DepthStats {
    /// Fraction of pixels with valid depth, in `[0, 1]`.
    pub valid_fraction: f64,
    /// Smallest valid depth, metres (0 if none).
    pub min_m: f32,
    /// Largest valid depth, metres (0 if none).
    pub max_m: f32,
}

/// A half-open rectangle of whole pixels, `[x0, x1) x [y0, y1)`: column `x0` is the first inside,
/// column `x1` the first outside.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
pub struct PixelRect {
    /// First column inside.
    pub x0: u32,
    /// First row inside.
    pub y0: u32,
    /// First column past the right edge.
    pub x1: u32,
    /// First row past the bottom edge.
    pub y1: u32,
}

impl PixelRect {
    /// The rectangle `[x0, x1) x [y0, y1)`.
    pub const fn new(x0: u32, y0: u32, x1: u32, y1: u32) -> Self {
        Self { x0, y0, x1, y1 }
    }

    /// Columns inside (0 when empty).
    pub fn width(&self) -> u32 {
        self.x1.saturating_sub(self.x0)
    }

    /// Rows inside (0 when empty).
    pub fn height(&self) -> u32 {
        self.y1.saturating_sub(self.y0)
    }

    /// Pixels inside.
    pub fn area(&self) -> u64 {
        u64::from(self.width()) * u64::from(self.height())
    }

    /// Whether no pixel is inside.
    pub fn is_empty(&self) -> bool {
        self.x1 <= self.x0 || self.y1 <= self.y0
    }

    /// The part inside an image of `width x height`.
    pub fn clipped_to(&self, width: u32, height: u32) -> Self {
        Self { x0: self.x0, y0: self.y0, x1: self.x1.min(width), y1: self.y1.min(height) }
    }
}

/// A binary pixel mask, row-major.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Mask {
    width: u32,
    height: u32,
    data: Vec<bool>,
}

impl Mask {
    /// An all-false mask.
    pub fn new(width: u32, height: u32) -> Self {
        Self { width, height, data: vec![false; width as usize * height as usize] }
    }
    /// Wraps row-major booleans.
    pub fn from_vec(width: u32, height: u32, data: Vec<bool>) -> Result<Self> {
        check_len(width, height, data.len(), "mask")?;
        Ok(Self { width, height, data })
    }
    /// A mask that is true inside the pixel rectangle `[x0, x1) x [y0, y1)` (clipped to the image).
    pub fn from_rect(width: u32, height: u32, x0: u32, y0: u32, x1: u32, y1: u32) -> Self {
        let mut m = Self::new(width, height);
        for v in y0.min(height)..y1.min(height) {
            for u in x0.min(width)..x1.min(width) {
                m.set(u, v, true);
            }
        }
        m
    }
    /// Width, in pixels.
    pub fn width(&self) -> u32 {
        self.width
    }
    /// Height, in pixels.
    pub fn height(&self) -> u32 {
        self.height
    }
    /// Row-major values.
    pub fn as_slice(&self) -> &[bool] {
        &self.data
    }
    /// Value at `(u, v)`; false outside the image.
    #[inline]
    pub fn get(&self, u: u32, v: u32) -> bool {
        u < self.width && v < self.height && self.data[v as usize * self.width as usize + u as usize]
    }
    /// Sets the value at `(u, v)`; ignored outside the image.
    #[inline]
    pub fn set(&mut self, u: u32, v: u32, value: bool) {
        if u < self.width && v < self.height {
            self.data[v as usize * self.width as usize + u as usize] = value;
        }
    }
    /// The smallest pixel rectangle `[x0, x1) x [y0, y1)` holding every true pixel; `None` if none.
    pub fn bounding_rect(&self) -> Option<PixelRect> {
        let w = self.width as usize;
        let (mut x0, mut y0, mut x1, mut y1) = (usize::MAX, usize::MAX, 0usize, 0usize);
        for (v, row) in self.data.chunks_exact(w.max(1)).enumerate() {
            let Some(first) = row.iter().position(|&b| b) else { continue };
            let last = row.iter().rposition(|&b| b).unwrap_or(first);
            x0 = x0.min(first);
            x1 = x1.max(last + 1);
            y0 = y0.min(v);
            y1 = v + 1;
        }
        (x0 != usize::MAX).then_some(PixelRect::new(x0 as u32, y0 as u32, x1 as u32, y1 as u32))
    }

    /// Number of true pixels.
    pub fn count(&self) -> usize {
        self.data.iter().filter(|&&b| b).count()
    }
}

pub(crate) fn check_len(width: u32, height: u32, len: usize, what: &str) -> Result<()> {
    let expected = width as usize * height as usize;
    if len != expected {
        return Err(GeometryError::SizeMismatch(format!(
            "{what} buffer has {len} values, {width}x{height} needs {expected}"
        )));
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn raw_depth_conversion_and_sentinels() {
        let d = DepthImage::from_raw_u16(2, 2, &[0, 1000, 65535, 2500], 1000.0, Some(65535)).unwrap();
        assert_eq!(d.as_slice(), &[0.0, 1.0, 0.0, 2.5]);
        let s = d.stats();
        assert_eq!((s.valid_fraction, s.min_m, s.max_m), (0.5, 1.0, 2.5));
        assert!(DepthImage::from_raw_u16(2, 2, &[0; 3], 1000.0, None).is_err());
        assert!(DepthImage::from_raw_u16(1, 1, &[1], 0.0, None).is_err());
    }

    #[test]
    fn nan_depth_becomes_invalid() {
        let d = DepthImage::from_metres(3, 1, vec![f32::NAN, -1.0, 2.0]).unwrap();
        assert_eq!(d.as_slice(), &[0.0, 0.0, 2.0]);
        assert_eq!(d.get(3, 0), None);
    }

    #[test]
    fn rect_mask_is_clipped() {
        let m = Mask::from_rect(4, 3, 2, 1, 10, 10);
        assert_eq!(m.count(), 4);
        assert!(m.get(3, 2) && !m.get(1, 1) && !m.get(9, 9));
        assert_eq!(m.bounding_rect(), Some(PixelRect::new(2, 1, 4, 3)));
        assert_eq!(Mask::new(3, 3).bounding_rect(), None);
    }
}
