//! A posted frame: the multipart fields, their validation, and decoding the stored bytes into a
//! [`Frame`] for the engine.
//!
//! Fields of `POST /api/v1/sessions/{id}/frames` (`multipart/form-data`):
//! - `color`: a JPEG or PNG file (8-bit RGB, RGBA or grey);
//! - `depth`: a 16-bit single-channel PNG in the session's units (`depth_units_per_metre`, default 1000:
//!   millimetres, 0 invalid), or float32 metres (`.npy`, or raw little-endian `width x height` values
//!   sent with the part's content type `application/octet-stream` or a `.f32` file name);
//! - `pose`: `world_from_camera` as JSON, a 4x4 row-major array (`[[r00,r01,r02,tx],...]`) or 16 numbers,
//!   OpenCV camera axes (x right, y down, z forward), metres;
//! - `timestamp` (optional): seconds; `name` (optional): the frame's name (default: its `seq`, five
//!   digits); `seq` (optional): the frame's position in the stream, for idempotent retries.
//!
//! Both images must have the session camera's size. Everything is checked before the frame is stored;
//! a bad frame is a 4xx answer naming the field, and the session goes on.

use std::path::PathBuf;

use zing3d_datasets::{ColorEncoding, DepthEncoding, Frame, ImageLimits, decode_color, decode_depth};
use zing3d_geometry::{DepthImage, PinholeIntrinsics, pose_from_row_major};
use zing3d_store::FrameRow;

use crate::ServiceLimits;
use crate::error::{ApiError, Result, ServerError};

/// How a frame's depth bytes are encoded.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum DepthFormat {
    /// A 16-bit PNG in the session's units.
    Png16,
    /// Raw little-endian float32 metres.
    F32,
    /// A `.npy` array of float32 (or float64) metres.
    Npy,
}

impl DepthFormat {
    pub(crate) fn name(self) -> String {
        match self {
            Self::Png16 => "png16",
            Self::F32 => "f32",
            Self::Npy => "npy",
        }
        .into()
    }

    fn from_name(s: &str) -> Option<Self> {
        match s {
            "png16" => Some(Self::Png16),
            "f32" => Some(Self::F32),
            "npy" => Some(Self::Npy),
            _ => None,
        }
    }
}

/// A frame as posted, validated; its bytes are what the store keeps.
#[derive(Debug, Clone)]
pub(crate) struct IncomingFrame {
    pub seq: Option<u64>,
    pub name: Option<String>,
    pub timestamp_s: Option<f64>,
    /// The pose as 16 row-major numbers in JSON.
    pub pose_json: String,
    pub color_format: String,
    pub color: Vec<u8>,
    pub depth_format: DepthFormat,
    pub depth: Vec<u8>,
}

/// The raw parts of a multipart frame.
#[derive(Debug, Default)]
pub(crate) struct FrameParts {
    pub color: Option<Vec<u8>>,
    pub depth: Option<(Vec<u8>, Option<String>, Option<String>)>,
    pub pose: Option<String>,
    pub timestamp: Option<String>,
    pub name: Option<String>,
    pub seq: Option<String>,
}

/// Parses the 16 numbers of a pose given as a 4x4 or flat JSON array (422 naming the field when they
/// are not a rigid transform).
pub(crate) fn parse_pose(text: &str) -> Result<Vec<f64>, ApiError> {
    let bad = |m: &dyn std::fmt::Display| ApiError::unprocessable(format!("pose: {m}"));
    let v: serde_json::Value = serde_json::from_str(text).map_err(|e| bad(&format!("not JSON: {e}")))?;
    let flat: Vec<&serde_json::Value> = match v.as_array() {
        Some(rows) if rows.len() == 4 && rows.iter().all(serde_json::Value::is_array) => {
            let mut out = Vec::new();
            for r in rows {
                let r = r.as_array().map_or(&[][..], Vec::as_slice);
                if r.len() != 4 {
                    return Err(bad(&"each of the 4 rows must hold 4 numbers"));
                }
                out.extend(r.iter());
            }
            out
        }
        Some(values) if values.len() == 16 => values.iter().collect(),
        _ => return Err(bad(&"expected a 4x4 array (row-major) or 16 numbers")),
    };
    let values: Vec<f64> = flat
        .iter()
        .map(|x| x.as_f64().ok_or_else(|| bad(&"every entry must be a number")))
        .collect::<Result<_, _>>()?;
    pose_from_row_major(&values).map_err(|e| bad(&e))?;
    Ok(values)
}

/// Checks the parts of a posted frame against the session's camera and the limits, decoding both images
/// once. CPU work: call it off the async threads.
pub(crate) fn validate(
    parts: FrameParts,
    intrinsics: &PinholeIntrinsics,
    depth_units_per_metre: f32,
    limits: &ServiceLimits,
) -> Result<IncomingFrame, ApiError> {
    let bad = |m: &str| ApiError::unprocessable(m);
    let color =
        parts.color.ok_or_else(|| ApiError::bad_request("the field `color` (an image file) is missing"))?;
    let (depth, depth_type, depth_file) = parts
        .depth
        .ok_or_else(|| ApiError::bad_request("the field `depth` (an image or float32 file) is missing"))?;
    let pose_text = parts
        .pose
        .ok_or_else(|| ApiError::bad_request("the field `pose` (world_from_camera, 4x4) is missing"))?;
    let pose = parse_pose(&pose_text)?;
    let timestamp_s = match parts.timestamp {
        None => None,
        Some(t) => {
            let v: f64 = t.trim().parse().map_err(|_| bad(&format!("timestamp {t:?} is not a number")))?;
            if !v.is_finite() {
                return Err(bad("timestamp must be finite"));
            }
            Some(v)
        }
    };
    let seq = match parts.seq {
        None => None,
        Some(s) => {
            Some(s.trim().parse::<u64>().map_err(|_| bad(&format!("seq {s:?} is not a whole number")))?)
        }
    };
    let max_name = limits.max_frame_name_chars;
    if let Some(n) = &parts.name
        && (n.is_empty() || n.chars().count() > max_name || n.chars().any(char::is_control))
    {
        return Err(bad(&format!("name must be 1 to {max_name} printable characters")));
    }
    let image_limits = &limits.image;
    let (w, h) = (intrinsics.width, intrinsics.height);
    // The header's size is checked before decoding: a few hundred bytes may claim a large image that
    // takes a second of CPU to decode.
    if let Some((cw, ch)) = header_dimensions(&color)
        && (cw, ch) != (w, h)
    {
        return Err(bad(&format!("color is {cw}x{ch}, the session's camera is {w}x{h}")));
    }
    let (rgb, damage) = decode_color(&color, ColorEncoding::ImageFile, image_limits)
        .map_err(|e| bad(&format!("color: {e}")))?;
    if let Some(d) = damage {
        return Err(bad(&format!("color: {d}")));
    }
    if rgb.dimensions() != (w, h) {
        return Err(bad(&format!(
            "color is {}x{}, the session's camera is {w}x{h}",
            rgb.width(),
            rgb.height()
        )));
    }
    let is_raw = depth_type.as_deref() == Some("application/octet-stream")
        || depth_file.as_deref().is_some_and(|f| f.ends_with(".f32"));
    let is_npy = depth.starts_with(b"\x93NUMPY");
    let depth_format = if is_npy {
        DepthFormat::Npy
    } else if is_raw {
        DepthFormat::F32
    } else {
        DepthFormat::Png16
    };
    if depth_format == DepthFormat::Png16
        && let Some((dw, dh)) = header_dimensions(&depth)
        && (dw, dh) != (w, h)
    {
        return Err(bad(&format!("depth is {dw}x{dh}, the session's camera is {w}x{h}")));
    }
    let image = decode_depth_bytes(&depth, depth_format, w, h, depth_units_per_metre, image_limits)
        .map_err(|e| bad(&format!("depth: {e}")))?;
    if (image.width(), image.height()) != (w, h) {
        return Err(bad(&format!(
            "depth is {}x{}, the session's camera is {w}x{h}",
            image.width(),
            image.height()
        )));
    }
    Ok(IncomingFrame {
        seq,
        name: parts.name,
        timestamp_s,
        pose_json: serde_json::to_string(&pose).map_err(|e| ApiError::internal(format!("pose: {e}")))?,
        color_format: "image".into(),
        color,
        depth_format,
        depth,
    })
}

/// The size an image file's header claims, without decoding it.
fn header_dimensions(bytes: &[u8]) -> Option<(u32, u32)> {
    image::ImageReader::new(std::io::Cursor::new(bytes)).with_guessed_format().ok()?.into_dimensions().ok()
}

fn decode_depth_bytes(
    bytes: &[u8],
    format: DepthFormat,
    width: u32,
    height: u32,
    units_per_metre: f32,
    limits: &ImageLimits,
) -> Result<DepthImage> {
    match format {
        DepthFormat::Png16 => {
            decode_depth(bytes, DepthEncoding::Integer { units_per_metre, invalid: None }, limits)
                .map_err(ServerError::Frame)
        }
        DepthFormat::Npy => decode_depth(bytes, DepthEncoding::Npy { units_per_metre: 1.0 }, limits)
            .map_err(ServerError::Frame),
        DepthFormat::F32 => {
            let expected = width as usize * height as usize * 4;
            if bytes.len() != expected {
                return Err(ServerError::Frame(format!(
                    "raw float32 depth holds {} bytes, a {width}x{height} image needs {expected}",
                    bytes.len()
                )));
            }
            let metres: Vec<f32> =
                bytes.chunks_exact(4).map(|b| f32::from_le_bytes([b[0], b[1], b[2], b[3]])).collect();
            Ok(DepthImage::from_metres(width, height, metres)?)
        }
    }
}

/// Decodes a stored frame row into a [`Frame`] (its `index` is set by the caller), within the limits its
/// images were accepted under.
pub(crate) fn decode_row(
    row: &FrameRow,
    session: &str,
    intrinsics: &PinholeIntrinsics,
    depth_units_per_metre: f32,
    limits: &ImageLimits,
) -> Result<Frame> {
    let released = |what: &str| ServerError::Frame(format!("its {what} image was released"));
    let color = row.color.as_deref().ok_or_else(|| released("colour"))?;
    let depth = row.depth.as_deref().ok_or_else(|| released("depth"))?;
    let (rgb, _) = decode_color(color, ColorEncoding::ImageFile, limits).map_err(ServerError::Frame)?;
    let format = row
        .depth_format
        .as_deref()
        .and_then(DepthFormat::from_name)
        .ok_or_else(|| ServerError::Frame(format!("unknown depth format {:?}", row.depth_format)))?;
    let depth = decode_depth_bytes(
        depth,
        format,
        intrinsics.width,
        intrinsics.height,
        depth_units_per_metre,
        limits,
    )?;
    let values: Vec<f64> =
        serde_json::from_str(&row.world_from_camera).map_err(ServerError::json("stored pose"))?;
    let world_from_camera =
        pose_from_row_major(&values).map_err(|e| ServerError::Frame(format!("stored pose: {e}")))?;
    Ok(Frame {
        index: 0,
        name: row.name.clone(),
        source_index: usize::try_from(row.seq).unwrap_or(usize::MAX),
        timestamp_s: row.timestamp_s,
        color: rgb,
        depth,
        intrinsics: *intrinsics,
        color_intrinsics: None,
        world_from_camera,
        instances: None,
        color_path: PathBuf::from(format!("session {session} frame {} colour", row.seq)),
        depth_path: PathBuf::from(format!("session {session} frame {} depth", row.seq)),
    })
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    use super::*;

    #[test]
    fn poses_are_read_as_4x4_or_16_numbers_and_bad_ones_are_named() {
        let id = "[[1,0,0,1],[0,1,0,2],[0,0,1,3],[0,0,0,1]]";
        assert_eq!(parse_pose(id).unwrap()[3], 1.0);
        assert_eq!(parse_pose("[1,0,0,0, 0,1,0,0, 0,0,1,0, 0,0,0,1]").unwrap().len(), 16);
        let message = |text: &str| parse_pose(text).unwrap_err().message;
        assert!(message("[[1,0,0],[0,1,0],[0,0,1]]").contains("4x4"));
        assert!(message("[[1,0,0,\"x\"],[0,1,0,0],[0,0,1,0],[0,0,0,1]]").contains("number"));
        assert!(message("[[2,0,0,0],[0,1,0,0],[0,0,1,0],[0,0,0,1]]").contains("orthonormal"));
        assert!(message("[[1,0,0,0],[0,1,0,0],[0,0,1,0],[0,0,1,1]]").contains("last row"));
        assert!(message("{").starts_with("pose: not JSON"));
    }

    fn png(img: &image::DynamicImage) -> Vec<u8> {
        let mut out = Vec::new();
        img.write_to(&mut std::io::Cursor::new(&mut out), image::ImageFormat::Png).unwrap();
        out
    }

    fn parts(w: u32, h: u32) -> FrameParts {
        let color = png(&image::DynamicImage::ImageRgb8(image::RgbImage::new(w, h)));
        let depth = png(&image::DynamicImage::ImageLuma16(image::ImageBuffer::from_pixel(
            w,
            h,
            image::Luma([1500u16]),
        )));
        FrameParts {
            color: Some(color),
            depth: Some((depth, Some("image/png".into()), Some("d.png".into()))),
            pose: Some("[[1,0,0,0],[0,1,0,0],[0,0,1,0],[0,0,0,1]]".into()),
            ..FrameParts::default()
        }
    }

    #[test]
    fn a_frame_is_validated_against_the_camera_and_decodes_back() {
        let k = PinholeIntrinsics::new(8, 6, 5.0, 5.0, 4.0, 3.0).unwrap();
        let f = validate(parts(8, 6), &k, 1000.0, &ServiceLimits::default()).unwrap();
        assert_eq!(f.depth_format, DepthFormat::Png16);
        let row = FrameRow {
            seq: 3,
            name: "x".into(),
            world_from_camera: f.pose_json.clone(),
            color: Some(f.color.clone()),
            depth: Some(f.depth.clone()),
            depth_format: Some(f.depth_format.name()),
            ..FrameRow::default()
        };
        let frame = decode_row(&row, "s", &k, 1000.0, &ImageLimits::default()).unwrap();
        assert!((frame.depth.get(2, 2).unwrap() - 1.5).abs() < 1e-6);
        // A progressive JPEG header claiming 5704x2048 in 163 bytes is refused from its header.
        let mut p = parts(8, 6);
        p.color = Some(
            std::fs::read(concat!(env!("CARGO_MANIFEST_DIR"), "/tests/data/claims_5704x2048.jpg")).unwrap(),
        );
        let e = validate(p, &k, 1000.0, &ServiceLimits::default()).unwrap_err();
        assert!(e.message.contains("5704") || e.message.contains("2048"), "{e}");
        let e = validate(parts(9, 6), &k, 1000.0, &ServiceLimits::default()).unwrap_err();
        assert!(e.message.contains("9x6") && e.status.as_u16() == 422, "{e}");
        let mut p = parts(8, 6);
        p.pose = Some("[[NaN]]".into());
        assert!(validate(p, &k, 1000.0, &ServiceLimits::default()).unwrap_err().message.starts_with("pose"));
    }

    #[test]
    fn raw_float32_depth_must_fill_the_image() {
        let k = PinholeIntrinsics::new(2, 2, 5.0, 5.0, 1.0, 1.0).unwrap();
        let mut p = parts(2, 2);
        let metres: Vec<u8> = [1.0f32, 2.0, f32::NAN, 0.5].iter().flat_map(|v| v.to_le_bytes()).collect();
        p.depth = Some((metres.clone(), Some("application/octet-stream".into()), None));
        let f = validate(p, &k, 1000.0, &ServiceLimits::default()).unwrap();
        assert_eq!(f.depth_format, DepthFormat::F32);
        let mut p = parts(2, 2);
        p.depth = Some((metres[..12].to_vec(), Some("application/octet-stream".into()), None));
        assert!(validate(p, &k, 1000.0, &ServiceLimits::default()).unwrap_err().message.contains("needs 16"));
    }
}
