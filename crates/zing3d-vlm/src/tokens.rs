//! Token estimates and prices.
//!
//! A provider that reports its usage is believed ([`crate::TokenUsage`] from the response); what it
//! does not report is estimated here by the provider's documented counting rule, and marked as an
//! estimate:
//! - **Text**: one token per 4 characters (Gemini's and OpenAI's documented rule of thumb), over the
//!   prompt, the frame captions, the response schema and, on the validation retry, the previous answer
//!   and the feedback.
//! - **Images** ([`ImageTokenRule`]), from the size of the image as sent:
//!   - `gemini-tiles` (Gemini 2.x): 258 tokens for an image whose sides are both at most 384 px,
//!     otherwise 258 per 768 x 768 tile (`ceil(w / 768) * ceil(h / 768)` tiles);
//!   - `fixed:N`: N tokens per image whatever its size (Gemini 3's `media_resolution` levels; its
//!     default for images, high, is 1120);
//!   - `openai-tiles` (OpenAI vision, `detail: high`): the image scaled to fit 2048 x 2048, then its
//!     short side to at most 768 px; 170 tokens per 512 x 512 tile plus 85;
//!   - `qwen-patches` (Qwen2-VL, Qwen2.5-VL): the smart-resized image in 28 x 28 patches, one token each,
//!     plus 2 for the vision start and end markers.
//!
//! `auto` picks by backend and model: `gemini-3*` models `fixed:1120`, other Gemini models (and the
//! simulator, which answers as Gemini does) `gemini-tiles`, OpenAI-compatible models named `qwen*`
//! `qwen-patches`, others `openai-tiles`.
//!
//! Prices ([`ModelPrice`]) come only from the configuration (`[prices."<model>"]`): nothing priced is
//! built in.

use std::collections::BTreeMap;

use serde::{Deserialize, Serialize};

use crate::error::{Error, Result};
use zing3d_scene2d::{ImageSizes, QWEN_FACTOR, qwen_smart_resize};

/// Characters per text token of the estimate.
pub const CHARS_PER_TOKEN: usize = 4;
/// Gemini 2.x: tokens of a small image, and of each tile of a larger one.
pub const GEMINI_TOKENS_PER_TILE: u64 = 258;
/// Gemini 2.x: an image with both sides at most this is one tile.
pub const GEMINI_SMALL_IMAGE_PX: u32 = 384;
/// Gemini 2.x: tile side.
pub const GEMINI_TILE_PX: u32 = 768;
/// Gemini 3: tokens of an image at the default (`high`) media resolution.
pub const GEMINI3_TOKENS_PER_IMAGE: u64 = 1120;

/// Estimated tokens of `text`.
#[must_use]
pub fn text_tokens(text: &str) -> u64 {
    text.chars().count().div_ceil(CHARS_PER_TOKEN) as u64
}

/// How a provider counts an image's input tokens.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ImageTokenRule {
    /// Gemini 2.x tiles.
    GeminiTiles,
    /// A fixed count per image.
    Fixed(u64),
    /// OpenAI's high-detail tiles.
    OpenAiTiles,
    /// Qwen-VL patches of the smart-resized image.
    QwenPatches {
        /// `min_pixels` of the smart resize.
        min_pixels: u64,
        /// `max_pixels` of the smart resize.
        max_pixels: u64,
    },
}

impl ImageTokenRule {
    /// Parses a configured rule: `auto` gives `None` (pick by model), else `gemini-tiles`, `fixed:N`,
    /// `openai-tiles` or `qwen-patches` (with the configured smart-resize bounds).
    ///
    /// # Errors
    /// [`Error::Config`] for anything else.
    pub fn parse(s: &str, qwen_min_pixels: u64, qwen_max_pixels: u64) -> Result<Option<Self>> {
        let s = s.trim();
        Ok(Some(match s {
            "auto" | "" => return Ok(None),
            "gemini-tiles" => Self::GeminiTiles,
            "openai-tiles" => Self::OpenAiTiles,
            "qwen-patches" => Self::QwenPatches { min_pixels: qwen_min_pixels, max_pixels: qwen_max_pixels },
            _ => match s.strip_prefix("fixed:").map(str::parse::<u64>) {
                Some(Ok(n)) => Self::Fixed(n),
                _ => {
                    return Err(Error::Config(format!(
                        "image_token_rule must be auto, gemini-tiles, openai-tiles, qwen-patches or fixed:N, got \
                         `{s}`"
                    )));
                }
            },
        }))
    }

    /// The rule `auto` picks for a backend (`gemini`, `openai`, `sim`, `replay`) and model.
    #[must_use]
    pub fn for_model(backend: &str, model: &str, qwen_min_pixels: u64, qwen_max_pixels: u64) -> Self {
        let m = model.rsplit('/').next().unwrap_or(model).to_ascii_lowercase();
        if m.starts_with("gemini-3") {
            return Self::Fixed(GEMINI3_TOKENS_PER_IMAGE);
        }
        match backend {
            "openai" if m.starts_with("qwen") => {
                Self::QwenPatches { min_pixels: qwen_min_pixels, max_pixels: qwen_max_pixels }
            }
            "openai" => Self::OpenAiTiles,
            _ => Self::GeminiTiles,
        }
    }

    /// Input tokens of one image of `width_px` x `height_px` as sent.
    #[must_use]
    pub fn tokens(&self, width_px: u32, height_px: u32) -> u64 {
        let (w, h) = (width_px.max(1), height_px.max(1));
        match *self {
            Self::GeminiTiles => {
                if w <= GEMINI_SMALL_IMAGE_PX && h <= GEMINI_SMALL_IMAGE_PX {
                    GEMINI_TOKENS_PER_TILE
                } else {
                    u64::from(w.div_ceil(GEMINI_TILE_PX))
                        * u64::from(h.div_ceil(GEMINI_TILE_PX))
                        * GEMINI_TOKENS_PER_TILE
                }
            }
            Self::Fixed(n) => n,
            Self::OpenAiTiles => {
                let (mut fw, mut fh) = (f64::from(w), f64::from(h));
                let fit = (2048.0 / fw.max(fh)).min(1.0);
                fw *= fit;
                fh *= fit;
                let short = (768.0 / fw.min(fh)).min(1.0);
                fw *= short;
                fh *= short;
                let tiles = (fw / 512.0).ceil() * (fh / 512.0).ceil();
                #[allow(clippy::cast_possible_truncation, clippy::cast_sign_loss)]
                let tiles = tiles as u64;
                170 * tiles + 85
            }
            Self::QwenPatches { min_pixels, max_pixels } => {
                let (rh, rw) = qwen_smart_resize(h, w, QWEN_FACTOR, min_pixels, max_pixels);
                u64::from(rh / QWEN_FACTOR) * u64::from(rw / QWEN_FACTOR) + 2
            }
        }
    }

    /// Input tokens of the images of a call, by their sent sizes.
    #[must_use]
    pub fn images_tokens(&self, sizes: &[ImageSizes]) -> u64 {
        sizes.iter().map(|s| self.tokens(s.sent_width_px, s.sent_height_px)).sum()
    }

    /// The rule as configured (`gemini-tiles`, `fixed:N`, ...).
    #[must_use]
    pub fn key(&self) -> String {
        match self {
            Self::GeminiTiles => "gemini-tiles".into(),
            Self::Fixed(n) => format!("fixed:{n}"),
            Self::OpenAiTiles => "openai-tiles".into(),
            Self::QwenPatches { .. } => "qwen-patches".into(),
        }
    }
}

/// The price of a model, per million tokens, in the configuration's currency.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ModelPrice {
    /// Per million input tokens (text and images).
    pub input_per_million: f64,
    /// Per million output tokens (thinking tokens are billed as output).
    pub output_per_million: f64,
    /// Currency of both, e.g. `USD`.
    #[serde(default = "default_currency")]
    pub currency: String,
}

fn default_currency() -> String {
    "USD".into()
}

/// Prices by model name (`[prices."gemini-2.5-flash-lite"]`).
pub type PriceTable = BTreeMap<String, ModelPrice>;

/// What a run cost, from its tokens and the model's configured price.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RunCost {
    /// Currency.
    pub currency: String,
    /// Cost of the input tokens.
    pub input: f64,
    /// Cost of the output and thinking tokens.
    pub output: f64,
    /// Sum.
    pub total: f64,
    /// Whether any token count behind it is an estimate.
    pub estimated: bool,
}

impl ModelPrice {
    /// Checks the prices are finite and not negative.
    ///
    /// # Errors
    /// [`Error::Config`] naming the model.
    pub fn validate(&self, model: &str) -> Result<()> {
        for (what, v) in
            [("input_per_million", self.input_per_million), ("output_per_million", self.output_per_million)]
        {
            if !(v.is_finite() && v >= 0.0) {
                return Err(Error::Config(format!("prices.\"{model}\".{what} must be >= 0, got {v}")));
            }
        }
        Ok(())
    }

    /// The cost of these token totals.
    #[must_use]
    #[allow(clippy::cast_precision_loss)]
    pub fn cost(&self, input_tokens: u64, output_tokens: u64, estimated: bool) -> RunCost {
        let input = input_tokens as f64 * self.input_per_million / 1e6;
        let output = output_tokens as f64 * self.output_per_million / 1e6;
        RunCost { currency: self.currency.clone(), input, output, total: input + output, estimated }
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;

    #[test]
    fn gemini_tiles_follow_the_documented_rule() {
        let r = ImageTokenRule::GeminiTiles;
        assert_eq!(r.tokens(384, 300), 258);
        assert_eq!(r.tokens(640, 480), 258);
        assert_eq!(r.tokens(1024, 768), 2 * 258);
        assert_eq!(r.tokens(1600, 900), 3 * 2 * 258);
        assert_eq!(ImageTokenRule::Fixed(1120).tokens(10, 10), 1120);
    }

    #[test]
    fn openai_tiles_follow_the_documented_rule() {
        let r = ImageTokenRule::OpenAiTiles;
        // OpenAI's worked examples: 1024 x 1024 -> 768 x 768, 4 tiles, 765 tokens; 2048 x 4096 ->
        // 768 x 1536, 6 tiles, 1105 tokens.
        assert_eq!(r.tokens(1024, 1024), 765);
        assert_eq!(r.tokens(2048, 4096), 1105);
        assert_eq!(r.tokens(512, 512), 255);
    }

    #[test]
    fn qwen_patches_count_the_resized_image() {
        let r = ImageTokenRule::QwenPatches {
            min_pixels: zing3d_scene2d::QWEN25_MIN_PIXELS,
            max_pixels: zing3d_scene2d::QWEN25_MAX_PIXELS,
        };
        // 640 x 480 resizes to 644 x 476 (multiples of 28): 23 x 17 patches.
        assert_eq!(r.tokens(640, 480), 23 * 17 + 2);
        assert!(r.tokens(320, 240) < r.tokens(640, 480) / 3);
    }

    #[test]
    fn auto_picks_by_backend_and_model_and_rules_parse() {
        let (lo, hi) = (zing3d_scene2d::QWEN25_MIN_PIXELS, zing3d_scene2d::QWEN25_MAX_PIXELS);
        assert_eq!(
            ImageTokenRule::for_model("gemini", "gemini-2.5-flash", lo, hi),
            ImageTokenRule::GeminiTiles
        );
        assert_eq!(
            ImageTokenRule::for_model("gemini", "models/gemini-3-pro", lo, hi),
            ImageTokenRule::Fixed(1120)
        );
        assert!(matches!(
            ImageTokenRule::for_model("openai", "Qwen/Qwen2.5-VL-7B-Instruct", lo, hi),
            ImageTokenRule::QwenPatches { .. }
        ));
        assert_eq!(ImageTokenRule::for_model("openai", "gpt-4o", lo, hi), ImageTokenRule::OpenAiTiles);
        assert_eq!(ImageTokenRule::for_model("sim", "sim", lo, hi), ImageTokenRule::GeminiTiles);
        assert_eq!(ImageTokenRule::parse("auto", lo, hi).unwrap(), None);
        assert_eq!(ImageTokenRule::parse("fixed:560", lo, hi).unwrap(), Some(ImageTokenRule::Fixed(560)));
        assert!(ImageTokenRule::parse("fixed:x", lo, hi).is_err());
        assert!(ImageTokenRule::parse("tiles", lo, hi).is_err());
        assert_eq!(text_tokens("abcdefgh"), 2);
        assert_eq!(text_tokens("abcdefghi"), 3);
    }

    #[test]
    fn prices_turn_tokens_into_money() {
        let p = ModelPrice { input_per_million: 0.1, output_per_million: 0.4, currency: "USD".into() };
        let c = p.cost(2_000_000, 500_000, true);
        assert!(
            (c.input - 0.2).abs() < 1e-12 && (c.output - 0.2).abs() < 1e-12 && (c.total - 0.4).abs() < 1e-12
        );
        assert!(c.estimated);
        let bad = ModelPrice { input_per_million: -1.0, ..p };
        assert!(bad.validate("m").is_err());
        let t: PriceTable = toml::from_str(
            "[\"gemini-2.5-flash-lite\"]\ninput_per_million = 0.1\noutput_per_million = 0.4\n",
        )
        .unwrap();
        assert_eq!(t["gemini-2.5-flash-lite"].currency, "USD");
    }
}
