//! Box conventions of the models, and their normalisation to pixel boxes of the original frame.
//!
//! | convention | order | range | models |
//! |---|---|---|---|
//! | [`BoxConvention::GeminiYxyx1000`] | `[ymin, xmin, ymax, xmax]` | 0..1000 of height / width | Gemini, the reference files |
//! | [`BoxConvention::Xyxy1000`] | `[x1, y1, x2, y2]` | 0..1000 | Qwen2-VL, Qwen3-VL |
//! | [`BoxConvention::XyxyAbsolute`] | `[x1, y1, x2, y2]` | pixels of the image as resized for the model | Qwen2.5-VL |
//!
//! Qwen2.5-VL resizes every image with `smart_resize` before the vision encoder, and its boxes are
//! in pixels of that resized image: both sides rounded to a multiple of `factor` (28), then, if the
//! area leaves `[min_pixels, max_pixels]`, scaled by `beta = sqrt(h*w / max_pixels)` (floor to the
//! factor) or `beta = sqrt(min_pixels / (h*w))` (ceil to the factor). See [`qwen_smart_resize`].

use serde::{Deserialize, Serialize};

use crate::graph::PixelBox;

/// Patch-merge factor of Qwen2-VL / Qwen2.5-VL (14 px patches, 2x2 merge).
pub const QWEN_FACTOR: u32 = 28;
/// `min_pixels` of the Qwen2.5-VL image processor (`preprocessor_config.json`).
pub const QWEN25_MIN_PIXELS: u64 = 3136;
/// `max_pixels` of the Qwen2.5-VL image processor (`preprocessor_config.json`).
pub const QWEN25_MAX_PIXELS: u64 = 12_845_056;

/// How the model resizes an image before it sees it (matters for absolute-pixel boxes).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum ModelResize {
    /// The model sees the image as sent.
    None,
    /// Qwen2-VL / Qwen2.5-VL `smart_resize`.
    QwenSmartResize {
        /// Both sides become multiples of this (28).
        factor: u32,
        /// Smallest area in pixels.
        min_pixels: u64,
        /// Largest area in pixels.
        max_pixels: u64,
    },
}

impl ModelResize {
    /// Qwen2.5-VL's processor defaults.
    pub const QWEN25_DEFAULT: Self = Self::QwenSmartResize {
        factor: QWEN_FACTOR,
        min_pixels: QWEN25_MIN_PIXELS,
        max_pixels: QWEN25_MAX_PIXELS,
    };

    /// `(width, height)` the model sees for an image sent at `(width_px, height_px)`.
    #[must_use]
    pub fn model_size(&self, width_px: u32, height_px: u32) -> (u32, u32) {
        match *self {
            Self::None => (width_px, height_px),
            Self::QwenSmartResize { factor, min_pixels, max_pixels } => {
                let (h, w) = qwen_smart_resize(height_px, width_px, factor, min_pixels, max_pixels);
                (w, h)
            }
        }
    }
}

/// A model's box convention, resolved (see the module docs).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum BoxConvention {
    /// `[ymin, xmin, ymax, xmax]` on 0..1000, y first (Gemini).
    GeminiYxyx1000,
    /// `[x1, y1, x2, y2]` on 0..1000 (Qwen2-VL, Qwen3-VL).
    Xyxy1000,
    /// `[x1, y1, x2, y2]` in pixels of the image as resized for the model (Qwen2.5-VL).
    XyxyAbsolute {
        /// How the model resized the image it was sent.
        resize: ModelResize,
    },
}

impl BoxConvention {
    /// The default convention for a model name: Gemini models -> [`Self::GeminiYxyx1000`],
    /// Qwen2.5-VL -> [`Self::XyxyAbsolute`] with smart-resize, Qwen2-VL / Qwen3-VL and anything
    /// else -> [`Self::Xyxy1000`].
    #[must_use]
    pub fn default_for_model(model: &str) -> Self {
        let m = model.to_ascii_lowercase().replace(['_', ' '], "-");
        if m.contains("gemini") {
            Self::GeminiYxyx1000
        } else if m.contains("qwen2.5-vl") || m.contains("qwen2.5vl") {
            Self::XyxyAbsolute { resize: ModelResize::QWEN25_DEFAULT }
        } else {
            Self::Xyxy1000
        }
    }

    /// One line for the prompt telling the model how to write `box_2d`.
    #[must_use]
    pub fn prompt_description(&self, sent_width_px: u32, sent_height_px: u32) -> String {
        match self {
            Self::GeminiYxyx1000 => "[ymin, xmin, ymax, xmax], each normalised to 0..1000 of the \
                                     image height (y) and width (x), y first"
                .to_owned(),
            Self::Xyxy1000 => "[x1, y1, x2, y2] (top-left, bottom-right), each normalised to \
                               0..1000 of the image width (x) and height (y)"
                .to_owned(),
            Self::XyxyAbsolute { resize } => {
                let (w, h) = resize.model_size(sent_width_px, sent_height_px);
                format!(
                    "[x1, y1, x2, y2] (top-left, bottom-right) in absolute pixel coordinates of \
                     the image as you see it ({w}x{h})"
                )
            }
        }
    }

    /// A short stable name, used in cache keys and reports.
    #[must_use]
    pub fn key(&self) -> String {
        match self {
            Self::GeminiYxyx1000 => "gemini_yxyx_1000".into(),
            Self::Xyxy1000 => "xyxy_1000".into(),
            Self::XyxyAbsolute { resize: ModelResize::None } => "xyxy_absolute".into(),
            Self::XyxyAbsolute {
                resize: ModelResize::QwenSmartResize { factor, min_pixels, max_pixels },
            } => format!("xyxy_absolute_qwen_{factor}_{min_pixels}_{max_pixels}"),
        }
    }
}

/// The image sizes a box refers to.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ImageSizes {
    /// Original frame width, in pixels.
    pub original_width_px: u32,
    /// Original frame height, in pixels.
    pub original_height_px: u32,
    /// Width of the image as sent to the model (after our downscale), in pixels.
    pub sent_width_px: u32,
    /// Height of the image as sent to the model, in pixels.
    pub sent_height_px: u32,
}

impl ImageSizes {
    /// Sizes for an image sent at its original size.
    #[must_use]
    pub fn unscaled(width_px: u32, height_px: u32) -> Self {
        Self {
            original_width_px: width_px,
            original_height_px: height_px,
            sent_width_px: width_px,
            sent_height_px: height_px,
        }
    }
}

/// What normalising one box did.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum BoxOutcome {
    /// Inside the image as given.
    Inside(PixelBox),
    /// Partly outside; clipped to the image.
    Clipped(PixelBox),
    /// Unusable: the reason says why.
    Dropped(&'static str),
}

/// Converts a box in `convention` to a pixel box of the original frame, without clipping.
///
/// Coordinates scale linearly: for 0..1000 conventions `x_px = x / 1000 * original_width_px`; for
/// absolute ones `x_px = x / model_width_px * original_width_px`, where the model size comes from
/// [`ModelResize::model_size`] of the sent size. `None` when a coordinate is not finite or the model
/// size is zero.
#[must_use]
pub fn unclipped_pixel_box(raw: [f64; 4], convention: BoxConvention, sizes: ImageSizes) -> Option<PixelBox> {
    if raw.iter().any(|v| !v.is_finite()) {
        return None;
    }
    let w = f64::from(sizes.original_width_px);
    let h = f64::from(sizes.original_height_px);
    let (x0, y0, x1, y1) = match convention {
        BoxConvention::GeminiYxyx1000 => (raw[1], raw[0], raw[3], raw[2]),
        BoxConvention::Xyxy1000 | BoxConvention::XyxyAbsolute { .. } => (raw[0], raw[1], raw[2], raw[3]),
    };
    let (sx, sy) = match convention {
        BoxConvention::GeminiYxyx1000 | BoxConvention::Xyxy1000 => (w / 1000.0, h / 1000.0),
        BoxConvention::XyxyAbsolute { resize } => {
            let (mw, mh) = resize.model_size(sizes.sent_width_px, sizes.sent_height_px);
            if mw == 0 || mh == 0 {
                return None;
            }
            (w / f64::from(mw), h / f64::from(mh))
        }
    };
    Some(PixelBox { x_min: x0 * sx, y_min: y0 * sy, x_max: x1 * sx, y_max: y1 * sy })
}

/// Converts a box in `convention` to a pixel box of the original frame, clipped to the image
/// (see [`unclipped_pixel_box`] for the scaling). Non-finite, inverted, empty or fully outside
/// boxes are dropped.
#[must_use]
pub fn pixel_box_from_model(raw: [f64; 4], convention: BoxConvention, sizes: ImageSizes) -> BoxOutcome {
    let Some(unclipped) = unclipped_pixel_box(raw, convention, sizes) else {
        return BoxOutcome::Dropped("non-finite coordinate or empty model image");
    };
    let w = f64::from(sizes.original_width_px);
    let h = f64::from(sizes.original_height_px);
    if unclipped.x_max <= unclipped.x_min || unclipped.y_max <= unclipped.y_min {
        return BoxOutcome::Dropped("inverted or empty box");
    }
    let clipped = PixelBox {
        x_min: unclipped.x_min.clamp(0.0, w),
        y_min: unclipped.y_min.clamp(0.0, h),
        x_max: unclipped.x_max.clamp(0.0, w),
        y_max: unclipped.y_max.clamp(0.0, h),
    };
    if clipped.x_max <= clipped.x_min || clipped.y_max <= clipped.y_min {
        return BoxOutcome::Dropped("box lies outside the image");
    }
    if clipped == unclipped { BoxOutcome::Inside(clipped) } else { BoxOutcome::Clipped(clipped) }
}

/// Qwen2-VL / Qwen2.5-VL `smart_resize`: returns `(height, width)` of the image the model sees.
///
/// Both sides are rounded (ties to even, as Python's `round`) to a multiple of `factor`, at least
/// `factor`; if the area then exceeds `max_pixels` the image is scaled down by
/// `beta = sqrt(h*w / max_pixels)` and floored to the factor, if below `min_pixels` scaled up by
/// `beta = sqrt(min_pixels / (h*w))` and ceiled to the factor.
#[must_use]
pub fn qwen_smart_resize(
    height_px: u32,
    width_px: u32,
    factor: u32,
    min_pixels: u64,
    max_pixels: u64,
) -> (u32, u32) {
    let factor_f = f64::from(factor.max(1));
    let h = f64::from(height_px.max(1));
    let w = f64::from(width_px.max(1));
    let round_to = |v: f64| (v / factor_f).round_ties_even() * factor_f;
    let floor_to = |v: f64| (v / factor_f).floor() * factor_f;
    let ceil_to = |v: f64| (v / factor_f).ceil() * factor_f;
    let mut h_bar = factor_f.max(round_to(h));
    let mut w_bar = factor_f.max(round_to(w));
    #[allow(clippy::cast_precision_loss)]
    let (min_p, max_p) = (min_pixels as f64, max_pixels as f64);
    if h_bar * w_bar > max_p {
        let beta = (h * w / max_p).sqrt();
        h_bar = factor_f.max(floor_to(h / beta));
        w_bar = factor_f.max(floor_to(w / beta));
    } else if h_bar * w_bar < min_p {
        let beta = (min_p / (h * w)).sqrt();
        h_bar = ceil_to(h * beta);
        w_bar = ceil_to(w * beta);
    }
    #[allow(clippy::cast_possible_truncation, clippy::cast_sign_loss)]
    (h_bar as u32, w_bar as u32)
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;

    fn inside(outcome: BoxOutcome) -> PixelBox {
        match outcome {
            BoxOutcome::Inside(b) => b,
            other => panic!("expected inside, got {other:?}"),
        }
    }

    #[test]
    fn gemini_box_from_reference_chunk_00() {
        let b = inside(pixel_box_from_model(
            [228.0, 527.0, 792.0, 954.0],
            BoxConvention::GeminiYxyx1000,
            ImageSizes::unscaled(640, 480),
        ));
        assert!((b.x_min - 337.28).abs() < 1e-9);
        assert!((b.x_max - 610.56).abs() < 1e-9);
        assert!((b.y_min - 109.44).abs() < 1e-9);
        assert!((b.y_max - 380.16).abs() < 1e-9);
    }

    #[test]
    fn xyxy_1000_is_x_first() {
        let b = inside(pixel_box_from_model(
            [527.0, 228.0, 954.0, 792.0],
            BoxConvention::Xyxy1000,
            ImageSizes::unscaled(640, 480),
        ));
        assert!((b.x_min - 337.28).abs() < 1e-9);
        assert!((b.y_max - 380.16).abs() < 1e-9);
    }

    #[test]
    fn qwen25_smart_resize_matches_the_processor() {
        // 640x480 -> 644x476 (round 22.86 -> 23, 17.14 -> 17 patches of 28).
        assert_eq!(qwen_smart_resize(480, 640, 28, QWEN25_MIN_PIXELS, QWEN25_MAX_PIXELS), (476, 644));
        // Large image above max_pixels = 1280*28*28: scaled down, floored.
        let (h, w) = qwen_smart_resize(2000, 3000, 28, 3136, 1_003_520);
        assert_eq!(h % 28, 0);
        assert_eq!(w % 28, 0);
        assert!(u64::from(h) * u64::from(w) <= 1_003_520);
        assert_eq!((h, w), (812, 1204));
        // Tiny image below min_pixels: scaled up, ceiled.
        assert_eq!(qwen_smart_resize(10, 10, 28, 3136, 1_003_520), (56, 56));
    }

    #[test]
    fn qwen25_absolute_boxes_scale_from_the_resized_image() {
        let conv = BoxConvention::default_for_model("Qwen/Qwen2.5-VL-7B-Instruct");
        // Full resized image 644x476 maps to the full 640x480 frame.
        let b = inside(pixel_box_from_model([0.0, 0.0, 644.0, 476.0], conv, ImageSizes::unscaled(640, 480)));
        assert!((b.x_max - 640.0).abs() < 1e-9 && (b.y_max - 480.0).abs() < 1e-9);
        // Sent downscaled to 320x240: resized 308x252 (11 x 9 patches).
        let sizes = ImageSizes {
            original_width_px: 640,
            original_height_px: 480,
            sent_width_px: 320,
            sent_height_px: 240,
        };
        let b = inside(pixel_box_from_model([154.0, 126.0, 308.0, 252.0], conv, sizes));
        assert!((b.x_min - 320.0).abs() < 1e-9 && (b.y_min - 240.0).abs() < 1e-9);
    }

    #[test]
    fn defaults_per_model() {
        assert_eq!(BoxConvention::default_for_model("gemini-2.5-flash-lite"), BoxConvention::GeminiYxyx1000);
        assert_eq!(BoxConvention::default_for_model("Qwen2-VL-7B-Instruct"), BoxConvention::Xyxy1000);
        assert_eq!(BoxConvention::default_for_model("qwen3-vl:8b"), BoxConvention::Xyxy1000);
        assert_eq!(
            BoxConvention::default_for_model("qwen2.5vl:7b"),
            BoxConvention::XyxyAbsolute { resize: ModelResize::QWEN25_DEFAULT }
        );
    }

    #[test]
    fn out_of_range_boxes_clip_or_drop() {
        let sizes = ImageSizes::unscaled(640, 480);
        match pixel_box_from_model([-10.0, 0.0, 1005.0, 500.0], BoxConvention::GeminiYxyx1000, sizes) {
            BoxOutcome::Clipped(b) => {
                assert_eq!(b.y_min, 0.0);
                assert_eq!(b.y_max, 480.0);
            }
            other => panic!("{other:?}"),
        }
        for raw in [[500.0, 500.0, 400.0, 600.0], [1100.0, 0.0, 1200.0, 10.0], [f64::NAN, 0.0, 1.0, 1.0]] {
            assert!(matches!(
                pixel_box_from_model(raw, BoxConvention::GeminiYxyx1000, sizes),
                BoxOutcome::Dropped(_)
            ));
        }
    }

    proptest::proptest! {
        #[test]
        fn normalised_boxes_stay_inside_the_image(
            a in -2000.0f64..3000.0, b in -2000.0f64..3000.0,
            c in -2000.0f64..3000.0, d in -2000.0f64..3000.0,
            w in 1u32..4000, h in 1u32..4000,
        ) {
            for conv in [BoxConvention::GeminiYxyx1000, BoxConvention::Xyxy1000,
                         BoxConvention::XyxyAbsolute { resize: ModelResize::QWEN25_DEFAULT }] {
                if let BoxOutcome::Inside(p) | BoxOutcome::Clipped(p) =
                    pixel_box_from_model([a, b, c, d], conv, ImageSizes::unscaled(w, h))
                {
                    proptest::prop_assert!(p.x_min >= 0.0 && p.x_max <= f64::from(w));
                    proptest::prop_assert!(p.y_min >= 0.0 && p.y_max <= f64::from(h));
                    proptest::prop_assert!(p.x_min < p.x_max && p.y_min < p.y_max);
                }
            }
        }

        #[test]
        fn smart_resize_gives_multiples_of_the_factor(h in 28u32..5000, w in 28u32..5000) {
            proptest::prop_assume!(h.max(w) / h.min(w) < 200);
            let (rh, rw) = qwen_smart_resize(h, w, 28, 3136, 1_003_520);
            proptest::prop_assert_eq!(rh % 28, 0);
            proptest::prop_assert_eq!(rw % 28, 0);
            proptest::prop_assert!(u64::from(rh) * u64::from(rw) <= 1_003_520);
        }
    }
}
