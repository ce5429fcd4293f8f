//! Gemini 2.5 segmentation masks: decode and paste into the full frame.
//!
//! Gemini 2.5 returns, next to each `box_2d`, a `mask` string: a base64 PNG (often prefixed with
//! `data:image/png;base64,`) holding a probability map (0..255) of the box area only. To place it,
//! the box is turned into integer pixel bounds of the frame (`x0 = floor(x_min)`,
//! `x1 = ceil(x_max)`, likewise y), the map is resized bilinearly to `(x1 - x0) x (y1 - y0)` and
//! copied into a zero frame-sized map at `(x0, y0)`, dropping what falls outside the frame.
//! [`MASK_THRESHOLD`] turns probabilities into membership.

use base64::Engine as _;
use image::{GrayImage, imageops};

use crate::error::{Error, Result};
use zing3d_scene2d::{MASK_THRESHOLD, PixelBox};

/// Largest side of a decoded mask, pixels.
pub const MAX_MASK_SIDE_PX: u32 = 4096;

/// Decodes a base64 PNG mask (with or without a data-URL prefix) into a grey probability map.
///
/// # Errors
/// [`Error::Image`] when the text is not base64 or not a decodable image, or its header claims more
/// than [`MAX_MASK_SIDE_PX`] a side.
pub fn decode_mask_png(mask: &str) -> Result<GrayImage> {
    let payload = mask.trim().rsplit_once("base64,").map_or(mask.trim(), |(_, data)| data);
    let bytes = base64::engine::general_purpose::STANDARD
        .decode(payload.trim())
        .map_err(|e| Error::Image { context: "mask".into(), detail: format!("not base64: {e}") })?;
    let bad = |e: image::ImageError| Error::Image { context: "mask".into(), detail: e.to_string() };
    let mut reader = image::ImageReader::new(std::io::Cursor::new(&bytes))
        .with_guessed_format()
        .map_err(|e| Error::Image { context: "mask".into(), detail: e.to_string() })?;
    // A mask covers one box of one frame: a header claiming more is refused before it is allocated.
    let mut limits = image::Limits::default();
    limits.max_image_width = Some(MAX_MASK_SIDE_PX);
    limits.max_image_height = Some(MAX_MASK_SIDE_PX);
    limits.max_alloc = Some(64 << 20);
    reader.limits(limits);
    // A decoder that panics on malformed data loses the mask, not the run (see zing3d-datasets).
    let decoded = std::panic::catch_unwind(move || reader.decode())
        .map_err(|_| Error::Image {
            context: "mask".into(),
            detail: "the decoder panicked on malformed data".into(),
        })?
        .map_err(bad)?;
    Ok(decoded.to_luma8())
}

/// Resizes a box-area probability map to `box_px` and pastes it into a zero map of the frame size.
///
/// `box_px` is the box in pixels of the frame, not clipped (parts outside the frame are cut).
/// Returns `None` when the box covers no whole pixel of the frame.
#[must_use]
pub fn paste_mask_into_frame(
    box_mask: &GrayImage,
    box_px: PixelBox,
    frame_width_px: u32,
    frame_height_px: u32,
) -> Option<GrayImage> {
    #[allow(clippy::cast_possible_truncation)]
    let (x0, y0, x1, y1) = (
        box_px.x_min.floor() as i64,
        box_px.y_min.floor() as i64,
        box_px.x_max.ceil() as i64,
        box_px.y_max.ceil() as i64,
    );
    let (bw, bh) = (x1 - x0, y1 - y0);
    if bw <= 0 || bh <= 0 || box_mask.width() == 0 || box_mask.height() == 0 {
        return None;
    }
    // Bounded by the frame size times a small factor; larger boxes are nonsense.
    let limit = 4 * i64::from(frame_width_px.max(frame_height_px)).max(1);
    if bw > limit || bh > limit {
        return None;
    }
    #[allow(clippy::cast_possible_truncation, clippy::cast_sign_loss)]
    let resized = imageops::resize(box_mask, bw as u32, bh as u32, imageops::FilterType::Triangle);
    let mut frame = GrayImage::new(frame_width_px, frame_height_px);
    let mut any = false;
    for (bx, by, px) in resized.enumerate_pixels() {
        let fx = x0 + i64::from(bx);
        let fy = y0 + i64::from(by);
        if fx >= 0 && fy >= 0 && fx < i64::from(frame_width_px) && fy < i64::from(frame_height_px) {
            #[allow(clippy::cast_possible_truncation, clippy::cast_sign_loss)]
            frame.put_pixel(fx as u32, fy as u32, *px);
            any = true;
        }
    }
    any.then_some(frame)
}

/// Number of frame pixels whose probability exceeds [`MASK_THRESHOLD`].
#[must_use]
pub fn mask_area_px(mask: &GrayImage) -> usize {
    mask.pixels().filter(|p| p.0[0] > MASK_THRESHOLD).count()
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
pub(crate) fn encode_mask_png(mask: &GrayImage) -> String {
    let mut bytes = Vec::new();
    image::DynamicImage::ImageLuma8(mask.clone())
        .write_to(&mut std::io::Cursor::new(&mut bytes), image::ImageFormat::Png)
        .unwrap();
    format!("data:image/png;base64,{}", base64::engine::general_purpose::STANDARD.encode(bytes))
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;

    #[test]
    fn decodes_and_pastes_a_full_box_mask() {
        let box_mask = GrayImage::from_pixel(8, 8, image::Luma([255]));
        let text = encode_mask_png(&box_mask);
        let decoded = decode_mask_png(&text).unwrap();
        assert_eq!(decoded.dimensions(), (8, 8));
        let b = PixelBox { x_min: 10.0, y_min: 20.0, x_max: 30.0, y_max: 25.0 };
        let frame = paste_mask_into_frame(&decoded, b, 64, 48).unwrap();
        assert_eq!(frame.dimensions(), (64, 48));
        assert_eq!(mask_area_px(&frame), 20 * 5);
        assert_eq!(frame.get_pixel(10, 20).0[0], 255);
        assert_eq!(frame.get_pixel(9, 20).0[0], 0);
        assert_eq!(frame.get_pixel(30, 20).0[0], 0);
    }

    #[test]
    fn left_half_mask_lands_in_the_left_half_of_the_box() {
        let mut box_mask = GrayImage::new(4, 4);
        for y in 0..4 {
            for x in 0..2 {
                box_mask.put_pixel(x, y, image::Luma([255]));
            }
        }
        let b = PixelBox { x_min: 0.0, y_min: 0.0, x_max: 40.0, y_max: 40.0 };
        let frame = paste_mask_into_frame(&box_mask, b, 100, 100).unwrap();
        assert!(frame.get_pixel(5, 20).0[0] > MASK_THRESHOLD);
        assert!(frame.get_pixel(35, 20).0[0] <= MASK_THRESHOLD);
        assert_eq!(frame.get_pixel(60, 20).0[0], 0);
    }

    #[test]
    fn box_partly_outside_is_cut() {
        let box_mask = GrayImage::from_pixel(2, 2, image::Luma([200]));
        let b = PixelBox { x_min: -10.0, y_min: -10.0, x_max: 10.0, y_max: 10.0 };
        let frame = paste_mask_into_frame(&box_mask, b, 20, 20).unwrap();
        assert_eq!(mask_area_px(&frame), 100);
    }

    #[test]
    fn garbage_is_an_error_not_a_panic() {
        assert!(decode_mask_png("not base64 !!").is_err());
        assert!(decode_mask_png("data:image/png;base64,aGVsbG8=").is_err());
    }
}
