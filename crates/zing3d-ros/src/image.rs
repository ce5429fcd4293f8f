//! Image messages to pixels: raw `sensor_msgs/Image` converted here (row padding, channel order,
//! endianness); compressed images handed back as their encoded bytes, for the caller's decoder, with
//! `compressedDepth`'s header read.

use image::RgbImage;
use zing3d_geometry::DepthImage;

use crate::msgs::{CompressedImage, Image};

/// A colour message's pixels, or the encoded file the caller decodes.
#[derive(Debug)]
pub enum ColorPixels {
    /// Converted from a raw image.
    Rgb(RgbImage),
    /// A JPEG or PNG file's bytes (`CompressedImage`).
    Encoded(Vec<u8>),
}

/// A depth message's values, or the PNG the caller decodes.
#[derive(Debug)]
pub enum DepthPixels {
    /// Converted from a raw `16UC1` (millimetres) or `32FC1` (metres) image.
    Metres(DepthImage),
    /// A `compressedDepth` PNG of 16-bit values: millimetres for `16UC1`; for `32FC1`, quantised
    /// inverse depth, `metres = a / (v - b)` with `inverse = Some((a, b))`.
    Png {
        /// The PNG's bytes.
        png: Vec<u8>,
        /// The inverse-depth quantisation of a `32FC1` source.
        inverse: Option<(f32, f32)>,
    },
}

fn rows<'a>(img: &Image<'a>, bytes_per_px: usize) -> Result<impl Iterator<Item = &'a [u8]> + 'a, String> {
    let row = img.width as usize * bytes_per_px;
    let step = img.step as usize;
    if step < row {
        return Err(format!("{} image rows of {step} bytes cannot hold {} pixels", img.encoding, img.width));
    }
    let needed = step.saturating_mul(img.height.saturating_sub(1) as usize).saturating_add(row);
    if img.height > 0 && img.data.len() < needed {
        return Err(format!(
            "a {}x{} {} image needs {needed} bytes, the message holds {}",
            img.width,
            img.height,
            img.encoding,
            img.data.len()
        ));
    }
    let data = img.data;
    Ok((0..img.height as usize).map(move |r| &data[r * step..r * step + row]))
}

/// The pixels of a colour image (`rgb8`, `bgr8`, `rgba8`, `bgra8`, `mono8`, `8UC1`, `8UC3`).
///
/// # Errors
/// A message naming the encoding when it is not a colour one, or the data is short.
pub fn color_from_image(img: &Image<'_>) -> Result<RgbImage, String> {
    let enc = img.encoding.to_ascii_lowercase();
    // (bytes per pixel, index of red, of green, of blue)
    let (n, r, g, b) = match enc.as_str() {
        "rgb8" => (3, 0, 1, 2),
        "bgr8" | "8uc3" => (3, 2, 1, 0),
        "rgba8" => (4, 0, 1, 2),
        "bgra8" | "8uc4" => (4, 2, 1, 0),
        "mono8" | "8uc1" => (1, 0, 0, 0),
        other => {
            return Err(format!(
                "colour encoding {other:?} is not read (rgb8, bgr8, rgba8, bgra8, mono8 are); is this a depth topic?"
            ));
        }
    };
    let rows = rows(img, n)?;
    let mut out = Vec::with_capacity(img.width as usize * img.height as usize * 3);
    for row in rows {
        for px in row.chunks_exact(n) {
            out.extend_from_slice(&[px[r], px[g], px[b]]);
        }
    }
    RgbImage::from_raw(img.width, img.height, out).ok_or_else(|| "the colour image has no pixels".to_owned())
}

/// The depth of a raw image: `16UC1`/`mono16` millimetres (0 invalid) or `32FC1` metres (NaN, 0 invalid).
///
/// # Errors
/// A message naming the encoding when it is not a depth one, or the data is short.
pub fn depth_from_image(img: &Image<'_>) -> Result<DepthImage, String> {
    let enc = img.encoding.to_ascii_lowercase();
    let big = img.is_bigendian;
    let (w, h) = (img.width, img.height);
    match enc.as_str() {
        "16uc1" | "mono16" => {
            let rows = rows(img, 2)?;
            let mut raw = Vec::with_capacity(w as usize * h as usize);
            for row in rows {
                raw.extend(row.chunks_exact(2).map(|b| {
                    let b = [b[0], b[1]];
                    if big { u16::from_be_bytes(b) } else { u16::from_le_bytes(b) }
                }));
            }
            DepthImage::from_raw_u16(w, h, &raw, 1000.0, None).map_err(|e| e.to_string())
        }
        "32fc1" => {
            let rows = rows(img, 4)?;
            let mut m = Vec::with_capacity(w as usize * h as usize);
            for row in rows {
                m.extend(row.chunks_exact(4).map(|b| {
                    let b = [b[0], b[1], b[2], b[3]];
                    if big { f32::from_be_bytes(b) } else { f32::from_le_bytes(b) }
                }));
            }
            DepthImage::from_metres(w, h, m).map_err(|e| e.to_string())
        }
        other => {
            Err(format!("depth encoding {other:?} is not read (16UC1 millimetres and 32FC1 metres are)"))
        }
    }
}

const PNG_MAGIC: &[u8] = &[0x89, b'P', b'N', b'G'];

/// The depth of a `CompressedImage`: `compressedDepth` (its 12-byte header: format, two quantisation
/// parameters) or a plain 16-bit PNG.
///
/// # Errors
/// When the format is not one zing3d reads (RVL, JPEG depth).
pub fn depth_from_compressed(img: &CompressedImage<'_>) -> Result<DepthPixels, String> {
    let format = img.format.to_ascii_lowercase();
    if format.contains("rvl") {
        return Err(format!(
            "compressedDepth format {:?} (RVL) is not read; record PNG compressedDepth",
            img.format
        ));
    }
    let (png, header) = if img.data.starts_with(PNG_MAGIC) {
        (img.data, None)
    } else if img.data.len() > 12 && img.data[12..].starts_with(PNG_MAGIC) {
        (&img.data[12..], Some(&img.data[..12]))
    } else {
        return Err(format!(
            "depth in format {:?} is not a PNG (with or without the compressedDepth header)",
            img.format
        ));
    };
    let float = format.starts_with("32fc1");
    let inverse = match (float, header) {
        (true, Some(h)) => {
            let a = f32::from_le_bytes([h[4], h[5], h[6], h[7]]);
            let b = f32::from_le_bytes([h[8], h[9], h[10], h[11]]);
            if !(a.is_finite() && b.is_finite() && a != 0.0) {
                return Err(format!("32FC1 compressedDepth quantisation ({a}, {b}) is unusable"));
            }
            Some((a, b))
        }
        (true, None) => return Err("32FC1 compressedDepth without its quantisation header".into()),
        (false, _) => None,
    };
    Ok(DepthPixels::Png { png: png.to_vec(), inverse })
}

/// Metres from a `compressedDepth` PNG's 16-bit values.
///
/// # Errors
/// When the values and the size disagree.
pub fn depth_from_png_values(
    width: u32,
    height: u32,
    values: &[u16],
    inverse: Option<(f32, f32)>,
) -> Result<DepthImage, String> {
    match inverse {
        None => DepthImage::from_raw_u16(width, height, values, 1000.0, None).map_err(|e| e.to_string()),
        Some((a, b)) => {
            let m = values.iter().map(|&v| if v == 0 { 0.0 } else { a / (f32::from(v) - b) }).collect();
            DepthImage::from_metres(width, height, m).map_err(|e| e.to_string())
        }
    }
}

/// The colour of a message of either kind.
///
/// # Errors
/// As [`color_from_image`].
pub fn color_of_compressed(img: &CompressedImage<'_>) -> Result<ColorPixels, String> {
    let format = img.format.to_ascii_lowercase();
    if format.contains("compresseddepth") {
        return Err(format!("format {:?} is depth, not colour", img.format));
    }
    Ok(ColorPixels::Encoded(img.data.to_vec()))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::msgs::Header;

    fn img<'a>(w: u32, h: u32, enc: &str, step: u32, data: &'a [u8]) -> Image<'a> {
        Image {
            header: Header { stamp_ns: 0, frame_id: String::new() },
            height: h,
            width: w,
            encoding: enc.into(),
            is_bigendian: false,
            step,
            data,
        }
    }

    #[test]
    fn colour_channel_orders_and_row_padding_come_out_as_rgb() {
        // 2x2 bgr8 with 2 bytes of padding per row.
        let data = [3, 2, 1, 6, 5, 4, 0, 0, 9, 8, 7, 12, 11, 10, 0, 0];
        let rgb = color_from_image(&img(2, 2, "bgr8", 8, &data)).expect("bgr8");
        assert_eq!(rgb.as_raw(), &[1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12]);
        let mono = color_from_image(&img(2, 1, "mono8", 2, &[10, 20])).expect("mono8");
        assert_eq!(mono.as_raw(), &[10, 10, 10, 20, 20, 20]);
        assert!(color_from_image(&img(2, 2, "bgr8", 8, &data[..10])).is_err(), "short data");
        assert!(color_from_image(&img(2, 2, "16UC1", 4, &data)).is_err(), "depth as colour");
    }

    #[test]
    fn depth_in_millimetres_or_metres_becomes_metres_with_holes_at_zero() {
        let mm: Vec<u8> = [1500u16, 0, 65535, 250].iter().flat_map(|v| v.to_le_bytes()).collect();
        let d = depth_from_image(&img(2, 2, "16UC1", 4, &mm)).expect("16UC1");
        let same = DepthImage::from_raw_u16(2, 2, &[1500, 0, 65535, 250], 1000.0, None).expect("reference");
        assert_eq!(d.as_slice(), same.as_slice(), "millimetres as every 16-bit reader converts them");
        assert!((d.as_slice()[0] - 1.5).abs() < 1e-6 && d.as_slice()[1] == 0.0);
        let m: Vec<u8> = [1.5f32, f32::NAN, -1.0, 0.25].iter().flat_map(|v| v.to_le_bytes()).collect();
        let d = depth_from_image(&img(4, 1, "32FC1", 16, &m)).expect("32FC1");
        assert_eq!(d.as_slice(), &[1.5, 0.0, 0.0, 0.25]);
        let mut be = img(1, 1, "16UC1", 2, &[0x05, 0xDC]);
        be.is_bigendian = true;
        assert!((depth_from_image(&be).expect("big-endian").as_slice()[0] - 1.5).abs() < 1e-6);
    }

    #[test]
    fn compressed_depth_headers_are_read_and_rvl_is_refused() {
        let mut data = vec![1, 0, 0, 0];
        data.extend_from_slice(&2.0f32.to_le_bytes());
        data.extend_from_slice(&1.0f32.to_le_bytes());
        data.extend_from_slice(PNG_MAGIC);
        let c = |format: &str, data: &'static [u8]| CompressedImage {
            header: Header { stamp_ns: 0, frame_id: String::new() },
            format: format.into(),
            data,
        };
        let leaked: &'static [u8] = Box::leak(data.into_boxed_slice());
        match depth_from_compressed(&c("32FC1; compressedDepth png", leaked)).expect("32FC1") {
            DepthPixels::Png { inverse, png } => {
                assert_eq!(inverse, Some((2.0, 1.0)));
                assert!(png.starts_with(PNG_MAGIC));
            }
            DepthPixels::Metres(_) => unreachable!("compressed"),
        }
        assert!(matches!(
            depth_from_compressed(&c("16UC1; compressedDepth png", leaked)),
            Ok(DepthPixels::Png { inverse: None, .. })
        ));
        assert!(depth_from_compressed(&c("16UC1; compressedDepth rvl", leaked)).is_err());
        assert!(depth_from_compressed(&c("16UC1; compressedDepth png", &[0u8; 20])).is_err());
        let d = depth_from_png_values(2, 1, &[0, 3], Some((2.0, 1.0))).expect("inverse");
        assert_eq!(d.as_slice(), &[0.0, 1.0]);
    }
}
