//! Gemini 2.5 segmentation masks: decode and fit to their box.
//!
//! Gemini 2.5 returns, next to each `box_2d`, a `mask` string: a base64 PNG (often prefixed with
//! `data:image/png;base64,`) holding a probability map (0..255) of the box area only. To place it,
//! the box is turned into integer pixel bounds of the frame (`x0 = floor(x_min)`,
//! `x1 = ceil(x_max)`, likewise y), the map is resized bilinearly to `(x1 - x0) x (y1 - y0)` and what
//! falls inside the frame is kept: a mask costs its box's area, not the frame's. Masks are decoded only
//! when they are used (the parser's `ParseContext::masks`); otherwise an answer's mask text is skipped.
//! [`MASK_THRESHOLD`] turns probabilities into membership.

use base64::Engine as _;
use image::{GrayImage, imageops};

use crate::error::{Error, Result};
#[cfg(test)]
use zing3d_scene2d::ObjectView;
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

/// Resizes a box-area probability map to its box and keeps the part inside the frame: the mask as
/// [`zing3d_scene2d::ObjectView::mask`] holds it, covering `view_box.covering_pixels()` only (the box
/// clipped to the frame), never a frame-sized map.
///
/// `unclipped` is the box in pixels of the frame as the model drew it (parts outside the frame are
/// cut); `view_box` the same box clipped to the frame of `frame_width_px x frame_height_px`. Returns
/// `None` when the box covers no whole pixel of the frame.
#[must_use]
pub fn fit_mask_to_box(
    box_mask: &GrayImage,
    unclipped: PixelBox,
    view_box: PixelBox,
    frame_width_px: u32,
    frame_height_px: u32,
) -> Option<GrayImage> {
    #[allow(clippy::cast_possible_truncation)]
    let (x0, y0, x1, y1) = (
        unclipped.x_min.floor() as i64,
        unclipped.y_min.floor() as i64,
        unclipped.x_max.ceil() as i64,
        unclipped.y_max.ceil() as i64,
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
    let (cx0, cy0, cx1, cy1) = view_box.covering_pixels();
    let (cx1, cy1) = (cx1.min(frame_width_px), cy1.min(frame_height_px));
    if cx0 >= cx1 || cy0 >= cy1 {
        return None;
    }
    #[allow(clippy::cast_possible_truncation, clippy::cast_sign_loss)]
    let resized = imageops::resize(box_mask, bw as u32, bh as u32, imageops::FilterType::Triangle);
    let mut out = GrayImage::new(cx1 - cx0, cy1 - cy0);
    let mut any = false;
    for (ox, oy, px) in out.enumerate_pixels_mut() {
        let (rx, ry) = (i64::from(cx0 + ox) - x0, i64::from(cy0 + oy) - y0);
        #[allow(clippy::cast_possible_truncation, clippy::cast_sign_loss)]
        if rx >= 0 && ry >= 0 && rx < bw && ry < bh {
            *px = *resized.get_pixel(rx as u32, ry as u32);
            any = true;
        }
    }
    any.then_some(out)
}

/// Number of pixels of a probability map (a view's mask: its box's pixels) above [`MASK_THRESHOLD`].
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

    /// The view of a box with its fitted mask, read as the engine reads it.
    fn view(mask: &GrayImage, unclipped: PixelBox, w: u32, h: u32) -> Option<ObjectView> {
        let clip = |v: f64, n: u32| v.clamp(0.0, f64::from(n));
        let box_px = PixelBox {
            x_min: clip(unclipped.x_min, w),
            y_min: clip(unclipped.y_min, h),
            x_max: clip(unclipped.x_max, w),
            y_max: clip(unclipped.y_max, h),
        };
        let mask = fit_mask_to_box(mask, unclipped, box_px, w, h)?;
        Some(ObjectView { frame: 0, box_2d: [0.0; 4], box_px, mask: Some(mask) })
    }

    fn area(v: &ObjectView, w: u32, h: u32) -> usize {
        (0..h)
            .flat_map(|y| (0..w).map(move |x| (x, y)))
            .filter(|&(x, y)| v.mask_at(x, y) > MASK_THRESHOLD)
            .count()
    }

    #[test]
    fn decodes_and_fits_a_full_box_mask() {
        let box_mask = GrayImage::from_pixel(8, 8, image::Luma([255]));
        let text = encode_mask_png(&box_mask);
        let decoded = decode_mask_png(&text).unwrap();
        assert_eq!(decoded.dimensions(), (8, 8));
        let b = PixelBox { x_min: 10.0, y_min: 20.0, x_max: 30.0, y_max: 25.0 };
        let v = view(&decoded, b, 64, 48).unwrap();
        assert_eq!(area(&v, 64, 48), 20 * 5);
        assert_eq!(v.mask_at(10, 20), 255);
        assert_eq!(v.mask_at(9, 20), 0);
        assert_eq!(v.mask_at(30, 20), 0);
    }

    #[test]
    fn decoded_mask_storage_is_bounded_by_the_box_area_not_the_frame() {
        // Hardening issue, item 19: every mask became a full-frame map, so 300 objects x 10 boxes
        // with 1x1 masks on 1920x1080 frames took 2.4 GB.
        let one = GrayImage::from_pixel(1, 1, image::Luma([255]));
        let b = PixelBox { x_min: 100.2, y_min: 50.0, x_max: 140.0, y_max: 80.5 };
        let v = view(&one, b, 1920, 1080).unwrap();
        let m = v.mask.as_ref().unwrap();
        // floor/ceil of the edges: 100..140 x 50..81.
        assert_eq!(m.dimensions(), (40, 31));
        assert!(m.as_raw().len() as f64 <= (b.width_px() + 2.0) * (b.height_px() + 2.0));
        assert_eq!(area(&v, 1920, 1080), 40 * 31);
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
        let v = view(&box_mask, b, 100, 100).unwrap();
        assert!(v.mask_at(5, 20) > MASK_THRESHOLD);
        assert!(v.mask_at(35, 20) <= MASK_THRESHOLD);
        assert_eq!(v.mask_at(60, 20), 0);
    }

    #[test]
    fn box_partly_outside_is_cut() {
        let box_mask = GrayImage::from_pixel(2, 2, image::Luma([200]));
        let b = PixelBox { x_min: -10.0, y_min: -10.0, x_max: 10.0, y_max: 10.0 };
        let v = view(&box_mask, b, 20, 20).unwrap();
        assert_eq!(v.mask.as_ref().unwrap().dimensions(), (10, 10));
        assert_eq!(area(&v, 20, 20), 100);
        // The model's mask of its whole box is resized over the whole box: the kept quarter is the
        // lower-right one of the map.
        let mut quadrant = GrayImage::new(2, 2);
        quadrant.put_pixel(1, 1, image::Luma([255]));
        let v = view(&quadrant, b, 20, 20).unwrap();
        assert!(v.mask_at(8, 8) > MASK_THRESHOLD && v.mask_at(0, 0) <= MASK_THRESHOLD);
        // A box wholly outside keeps nothing.
        let outside = PixelBox { x_min: 30.0, y_min: 0.0, x_max: 40.0, y_max: 10.0 };
        assert!(view(&box_mask, outside, 20, 20).is_none());
    }

    #[test]
    fn a_full_frame_mask_of_an_older_store_still_reads_in_frame_pixels() {
        let mut frame = GrayImage::new(20, 20);
        frame.put_pixel(12, 7, image::Luma([255]));
        let b = PixelBox { x_min: 10.0, y_min: 5.0, x_max: 15.0, y_max: 10.0 };
        let v = ObjectView { frame: 0, box_2d: [0.0; 4], box_px: b, mask: Some(frame) };
        assert_eq!((v.mask_at(12, 7), v.mask_at(2, 2)), (255, 0));
    }

    #[test]
    fn garbage_is_an_error_not_a_panic() {
        assert!(decode_mask_png("not base64 !!").is_err());
        assert!(decode_mask_png("data:image/png;base64,aGVsbG8=").is_err());
    }
}
