//! JPEG encoding of chunk frames within the inline request size limit.

use std::sync::Arc;

use image::RgbImage;
use image::imageops::{self, FilterType};
use serde::{Deserialize, Serialize};

use crate::backend::{ChunkFrame, EncodedImage};
use crate::error::{Error, Result};
use zing3d_scene2d::ImageSizes;

/// Gemini's limit on a request with inline data, in bytes.
pub const GEMINI_INLINE_LIMIT_BYTES: usize = 20 * 1024 * 1024;
/// Bytes kept free in a request for the prompt, schema and JSON framing.
pub const REQUEST_OVERHEAD_BYTES: usize = 256 * 1024;
/// Each downscale step multiplies the long side by this.
const DOWNSCALE_STEP: f64 = 0.75;
/// No image is sent with a long side below this, in pixels.
pub const MIN_LONG_SIDE_PX: u32 = 128;

/// How frames are encoded for the request.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ImageEncodeConfig {
    /// JPEG quality, 1..=100.
    pub jpeg_quality: u8,
    /// Frames with a longer side are downscaled to this, in pixels (0: never).
    pub max_long_side_px: u32,
    /// Most bytes one request may have once images are base64-encoded.
    pub max_request_bytes: usize,
}

impl Default for ImageEncodeConfig {
    fn default() -> Self {
        Self { jpeg_quality: 85, max_long_side_px: 1024, max_request_bytes: GEMINI_INLINE_LIMIT_BYTES }
    }
}

impl ImageEncodeConfig {
    /// Checks ranges.
    ///
    /// # Errors
    /// [`Error::Config`] naming the bad key.
    pub fn validate(&self) -> Result<()> {
        if !(1..=100).contains(&self.jpeg_quality) {
            return Err(Error::Config(format!(
                "image.jpeg_quality must be 1..=100, got {}",
                self.jpeg_quality
            )));
        }
        if self.max_request_bytes <= REQUEST_OVERHEAD_BYTES {
            return Err(Error::Config(format!(
                "image.max_request_bytes must exceed {REQUEST_OVERHEAD_BYTES}"
            )));
        }
        Ok(())
    }
}

/// Length of `n` bytes once base64-encoded.
#[must_use]
pub fn base64_len(n: usize) -> usize {
    n.div_ceil(3) * 4
}

/// Encodes the frames as JPEG, downscaled to `max_long_side_px`, and further (by steps of 0.75)
/// until all images together, base64-encoded, fit `max_request_bytes` minus
/// [`REQUEST_OVERHEAD_BYTES`].
///
/// # Errors
/// [`Error::Image`] when encoding fails or even [`MIN_LONG_SIDE_PX`] images do not fit.
pub fn encode_frames(frames: &[ChunkFrame], cfg: &ImageEncodeConfig) -> Result<Vec<EncodedImage>> {
    let budget = cfg.max_request_bytes.saturating_sub(REQUEST_OVERHEAD_BYTES);
    let longest = frames.iter().map(|f| f.image.width().max(f.image.height())).max().unwrap_or(0);
    let mut long_side = if cfg.max_long_side_px == 0 { longest } else { longest.min(cfg.max_long_side_px) };
    loop {
        let encoded =
            frames.iter().map(|f| encode_one(f, long_side, cfg.jpeg_quality)).collect::<Result<Vec<_>>>()?;
        let total: usize = encoded.iter().map(|e| base64_len(e.jpeg.len())).sum();
        if total <= budget {
            return Ok(encoded);
        }
        if long_side <= MIN_LONG_SIDE_PX {
            return Err(Error::Image {
                context: format!("{} frames", frames.len()),
                detail: format!(
                    "{total} bytes of base64 images exceed the request limit of {budget} even at \
                     {long_side} px; send fewer frames per chunk"
                ),
            });
        }
        #[allow(clippy::cast_possible_truncation, clippy::cast_sign_loss)]
        let next = (f64::from(long_side) * DOWNSCALE_STEP) as u32;
        tracing::debug!(total, budget, long_side, next, "images too large for one request; downscaling");
        long_side = next.max(MIN_LONG_SIDE_PX);
    }
}

/// Parses a longest image side to send: `full` (0: the frame's own size) or pixels, at least
/// [`MIN_LONG_SIDE_PX`].
///
/// # Errors
/// A message for anything else.
pub fn parse_image_side(s: &str) -> std::result::Result<u32, String> {
    match s.trim() {
        "full" => Ok(0),
        n => match n.parse::<u32>() {
            Ok(px) if px >= MIN_LONG_SIDE_PX => Ok(px),
            _ => Err(format!("`{s}`: give `full` or a side of at least {MIN_LONG_SIDE_PX} pixels")),
        },
    }
}

/// The size a `width_px` x `height_px` frame is sent at when its long side is limited to
/// `max_long_side_px` (0: no limit): scaled with its aspect, each side rounded, at least 1.
#[must_use]
pub fn sent_size(width_px: u32, height_px: u32, max_long_side_px: u32) -> (u32, u32) {
    let long = width_px.max(height_px);
    if max_long_side_px == 0 || long <= max_long_side_px {
        return (width_px, height_px);
    }
    let scale = f64::from(max_long_side_px) / f64::from(long);
    #[allow(clippy::cast_possible_truncation, clippy::cast_sign_loss)]
    let side = |v: u32| ((f64::from(v) * scale).round() as u32).max(1);
    (side(width_px), side(height_px))
}

/// The sizes frames are sent at under `cfg`'s long-side limit, without encoding them (for backends
/// that take no images: their token estimates and resolution models). The further downscale that
/// fits a request's byte limit needs the JPEGs, and is not applied.
#[must_use]
pub fn planned_sizes(frames: &[ChunkFrame], cfg: &ImageEncodeConfig) -> Vec<ImageSizes> {
    frames
        .iter()
        .map(|f| {
            let (w, h) = f.image.dimensions();
            let (sent_width_px, sent_height_px) = sent_size(w, h, cfg.max_long_side_px);
            ImageSizes { original_width_px: w, original_height_px: h, sent_width_px, sent_height_px }
        })
        .collect()
}

fn encode_one(frame: &ChunkFrame, max_long_side_px: u32, quality: u8) -> Result<EncodedImage> {
    let (w, h) = frame.image.dimensions();
    if w == 0 || h == 0 {
        return Err(Error::Image { context: frame.name.clone(), detail: "empty image".into() });
    }
    let (nw, nh) = sent_size(w, h, max_long_side_px);
    let resized: Option<RgbImage> =
        ((nw, nh) != (w, h)).then(|| imageops::resize(frame.image.as_ref(), nw, nh, FilterType::Triangle));
    let img: &RgbImage = resized.as_ref().unwrap_or(frame.image.as_ref());
    let too_large = || Error::Image {
        context: frame.name.clone(),
        detail: format!("{}x{} exceeds the JPEG limit of 65535 px a side", img.width(), img.height()),
    };
    let jw = u16::try_from(img.width()).map_err(|_| too_large())?;
    let jh = u16::try_from(img.height()).map_err(|_| too_large())?;
    let mut jpeg = Vec::with_capacity(img.as_raw().len() / 8);
    jpeg_encoder::Encoder::new(&mut jpeg, quality)
        .encode(img.as_raw(), jw, jh, jpeg_encoder::ColorType::Rgb)
        .map_err(|e| Error::Image { context: frame.name.clone(), detail: e.to_string() })?;
    Ok(EncodedImage {
        name: frame.name.clone(),
        jpeg: Arc::new(jpeg),
        sizes: ImageSizes {
            original_width_px: w,
            original_height_px: h,
            sent_width_px: img.width(),
            sent_height_px: img.height(),
        },
    })
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;

    fn noisy_frame(name: &str, w: u32, h: u32) -> ChunkFrame {
        let mut state = 12345u32;
        let img = RgbImage::from_fn(w, h, |_, _| {
            state = state.wrapping_mul(1_103_515_245).wrapping_add(12345);
            let v = state.to_le_bytes();
            image::Rgb([v[1], v[2], v[3]])
        });
        ChunkFrame { name: name.into(), image: Arc::new(img) }
    }

    #[test]
    fn encodes_decodable_jpegs_and_downscales_long_side() {
        let frames = vec![noisy_frame("a", 640, 480), noisy_frame("b", 2000, 1000)];
        let cfg = ImageEncodeConfig { max_long_side_px: 1000, ..ImageEncodeConfig::default() };
        let enc = encode_frames(&frames, &cfg).unwrap();
        assert_eq!(enc[0].sizes, ImageSizes::unscaled(640, 480));
        assert_eq!((enc[1].sizes.sent_width_px, enc[1].sizes.sent_height_px), (1000, 500));
        assert_eq!(enc[1].sizes.original_width_px, 2000);
        let decoded = image::load_from_memory_with_format(&enc[1].jpeg, image::ImageFormat::Jpeg).unwrap();
        assert_eq!((decoded.width(), decoded.height()), (1000, 500));
    }

    #[test]
    fn request_limit_forces_downscale() {
        let frames: Vec<_> = (0..4).map(|i| noisy_frame(&i.to_string(), 640, 480)).collect();
        let unlimited = encode_frames(&frames, &ImageEncodeConfig::default()).unwrap();
        let full: usize = unlimited.iter().map(|e| base64_len(e.jpeg.len())).sum();
        let cfg = ImageEncodeConfig {
            max_request_bytes: REQUEST_OVERHEAD_BYTES + full / 2,
            ..ImageEncodeConfig::default()
        };
        let enc = encode_frames(&frames, &cfg).unwrap();
        let total: usize = enc.iter().map(|e| base64_len(e.jpeg.len())).sum();
        assert!(total <= full / 2);
        assert!(enc[0].sizes.sent_width_px < 640);
        let tiny = ImageEncodeConfig {
            max_request_bytes: REQUEST_OVERHEAD_BYTES + 10,
            ..ImageEncodeConfig::default()
        };
        assert!(encode_frames(&frames, &tiny).is_err());
    }

    #[test]
    fn planned_sizes_match_the_encoded_ones() {
        let frames = vec![noisy_frame("a", 640, 480), noisy_frame("b", 2000, 999)];
        for long in [0, 320, 640, 1000] {
            let cfg = ImageEncodeConfig { max_long_side_px: long, ..ImageEncodeConfig::default() };
            let enc: Vec<ImageSizes> =
                encode_frames(&frames, &cfg).unwrap().iter().map(|e| e.sizes).collect();
            assert_eq!(planned_sizes(&frames, &cfg), enc, "long side {long}");
        }
        assert_eq!(sent_size(640, 480, 320), (320, 240));
        assert_eq!(sent_size(640, 480, 0), (640, 480));
    }

    #[test]
    fn base64_length() {
        assert_eq!(base64_len(0), 0);
        assert_eq!(base64_len(1), 4);
        assert_eq!(base64_len(3), 4);
        assert_eq!(base64_len(4), 8);
    }
}
