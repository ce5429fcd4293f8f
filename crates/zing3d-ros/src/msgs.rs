//! The ROS 2 messages zing3d reads, decoded from CDR, and the message kinds by type name.
//!
//! Their layouts are the same in every ROS 2 distribution since Foxy, so each is decoded by a fixed
//! reader; a type zing3d does not know is named in the error, never guessed at.

use crate::cdr::{CdrReader, CdrResult, CdrWriter};

/// The kinds of message a bag's topics carry, as far as zing3d is concerned.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum MessageKind {
    /// `sensor_msgs/msg/Image`.
    Image,
    /// `sensor_msgs/msg/CompressedImage`.
    CompressedImage,
    /// `sensor_msgs/msg/CameraInfo`.
    CameraInfo,
    /// `tf2_msgs/msg/TFMessage`.
    Tf,
    /// `nav_msgs/msg/Odometry`.
    Odometry,
    /// `geometry_msgs/msg/PoseStamped`.
    PoseStamped,
    /// `geometry_msgs/msg/PoseWithCovarianceStamped` (AMCL, SLAM toolboxes).
    PoseWithCovarianceStamped,
}

impl MessageKind {
    /// The kind of a type name (`sensor_msgs/msg/Image`, or the ROS 1 style `sensor_msgs/Image`).
    pub fn of(type_name: &str) -> Option<Self> {
        let short = type_name.replace("/msg/", "/");
        Some(match short.as_str() {
            "sensor_msgs/Image" => Self::Image,
            "sensor_msgs/CompressedImage" => Self::CompressedImage,
            "sensor_msgs/CameraInfo" => Self::CameraInfo,
            "tf2_msgs/TFMessage" => Self::Tf,
            "nav_msgs/Odometry" => Self::Odometry,
            "geometry_msgs/PoseStamped" => Self::PoseStamped,
            "geometry_msgs/PoseWithCovarianceStamped" => Self::PoseWithCovarianceStamped,
            _ => return None,
        })
    }

    /// Whether messages of this kind are images.
    pub fn is_image(self) -> bool {
        matches!(self, Self::Image | Self::CompressedImage)
    }

    /// Whether messages of this kind are poses of one frame in another.
    pub fn is_pose(self) -> bool {
        matches!(self, Self::Odometry | Self::PoseStamped | Self::PoseWithCovarianceStamped)
    }
}

/// `std_msgs/Header`: the sensor time and the frame the data is in.
#[derive(Debug, Clone, PartialEq)]
pub struct Header {
    /// `stamp`, nanoseconds since the epoch of the bag's clock.
    pub stamp_ns: i64,
    /// `frame_id`.
    pub frame_id: String,
}

/// `sensor_msgs/Image`, its pixels borrowed from the payload.
#[derive(Debug, Clone, PartialEq)]
pub struct Image<'a> {
    /// The header.
    pub header: Header,
    /// Rows.
    pub height: u32,
    /// Columns.
    pub width: u32,
    /// `rgb8`, `bgr8`, `mono8`, `16UC1`, `32FC1`, ...
    pub encoding: String,
    /// Whether multi-byte pixels are big-endian.
    pub is_bigendian: bool,
    /// Bytes per row.
    pub step: u32,
    /// The pixels.
    pub data: &'a [u8],
}

/// `sensor_msgs/CompressedImage`, its bytes borrowed from the payload.
#[derive(Debug, Clone, PartialEq)]
pub struct CompressedImage<'a> {
    /// The header.
    pub header: Header,
    /// `jpeg`, `png`, `rgb8; jpeg compressed bgr8`, `16UC1; compressedDepth png`, ...
    pub format: String,
    /// The compressed bytes.
    pub data: &'a [u8],
}

/// `sensor_msgs/CameraInfo`, the fields zing3d uses.
#[derive(Debug, Clone, PartialEq)]
pub struct CameraInfo {
    /// The header.
    pub header: Header,
    /// Rows of the calibrated image.
    pub height: u32,
    /// Columns.
    pub width: u32,
    /// `plumb_bob`, `rational_polynomial`, `equidistant`, ...
    pub distortion_model: String,
    /// Distortion coefficients.
    pub d: Vec<f64>,
    /// The 3x3 intrinsic matrix, row-major.
    pub k: [f64; 9],
    /// Horizontal binning (0 or 1: none).
    pub binning_x: u32,
    /// Vertical binning.
    pub binning_y: u32,
}

/// A rigid transform: translation (metres) and rotation as a quaternion `[x, y, z, w]`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Transform {
    /// Translation.
    pub translation: [f64; 3],
    /// Rotation, `[x, y, z, w]`.
    pub rotation_xyzw: [f64; 4],
}

/// `geometry_msgs/TransformStamped`: `parent_from_child` at a time.
#[derive(Debug, Clone, PartialEq)]
pub struct TransformStamped {
    /// The header: its `frame_id` is the parent frame.
    pub header: Header,
    /// The child frame.
    pub child_frame_id: String,
    /// `parent_from_child`.
    pub transform: Transform,
}

/// A pose message (`Odometry`, `PoseStamped`, `PoseWithCovarianceStamped`) as a transform: the header's
/// frame from the child frame (`Odometry::child_frame_id`; empty for the stamped poses, which name none).
#[derive(Debug, Clone, PartialEq)]
pub struct PoseMessage {
    /// The header: its `frame_id` is the frame the pose is given in.
    pub header: Header,
    /// The frame whose pose this is, when the message names one.
    pub child_frame_id: Option<String>,
    /// `header_frame_from_child`.
    pub transform: Transform,
}

fn header(r: &mut CdrReader<'_>) -> CdrResult<Header> {
    let sec = r.i32()?;
    let nanosec = r.u32()?;
    let frame_id = r.string()?;
    Ok(Header { stamp_ns: i64::from(sec) * 1_000_000_000 + i64::from(nanosec), frame_id })
}

fn vector3(r: &mut CdrReader<'_>) -> CdrResult<[f64; 3]> {
    r.f64_array::<3>()
}

/// `geometry_msgs/Pose` and `Transform` share their layout: a point or vector, then a quaternion.
fn transform(r: &mut CdrReader<'_>) -> CdrResult<Transform> {
    Ok(Transform { translation: vector3(r)?, rotation_xyzw: r.f64_array::<4>()? })
}

/// The header of any stamped message (every kind here starts with one), without the rest.
pub fn decode_header(payload: &[u8]) -> CdrResult<Header> {
    header(&mut CdrReader::new(payload)?)
}

/// Decodes a `sensor_msgs/Image`.
pub fn decode_image(payload: &[u8]) -> CdrResult<Image<'_>> {
    let mut r = CdrReader::new(payload)?;
    Ok(Image {
        header: header(&mut r)?,
        height: r.u32()?,
        width: r.u32()?,
        encoding: r.string()?,
        is_bigendian: r.u8()? != 0,
        step: r.u32()?,
        data: r.bytes()?,
    })
}

/// Decodes a `sensor_msgs/CompressedImage`.
pub fn decode_compressed_image(payload: &[u8]) -> CdrResult<CompressedImage<'_>> {
    let mut r = CdrReader::new(payload)?;
    Ok(CompressedImage { header: header(&mut r)?, format: r.string()?, data: r.bytes()? })
}

/// Decodes a `sensor_msgs/CameraInfo` (the rectification and projection matrices and the region of
/// interest are read past).
pub fn decode_camera_info(payload: &[u8]) -> CdrResult<CameraInfo> {
    let mut r = CdrReader::new(payload)?;
    let header = header(&mut r)?;
    let height = r.u32()?;
    let width = r.u32()?;
    let distortion_model = r.string()?;
    let d = r.f64_seq()?;
    let k = r.f64_array::<9>()?;
    let _r = r.f64_array::<9>()?;
    let _p = r.f64_array::<12>()?;
    let binning_x = r.u32()?;
    let binning_y = r.u32()?;
    Ok(CameraInfo { header, height, width, distortion_model, d, k, binning_x, binning_y })
}

/// Decodes a `tf2_msgs/TFMessage`.
pub fn decode_tf(payload: &[u8]) -> CdrResult<Vec<TransformStamped>> {
    let mut r = CdrReader::new(payload)?;
    // A transform takes at least 8 + 4 + 4 + 56 bytes.
    let n = r.count(72)?;
    (0..n)
        .map(|_| {
            Ok(TransformStamped {
                header: header(&mut r)?,
                child_frame_id: r.string()?,
                transform: transform(&mut r)?,
            })
        })
        .collect()
}

/// Decodes a pose message of `kind` (`Odometry`, `PoseStamped` or `PoseWithCovarianceStamped`).
pub fn decode_pose(kind: MessageKind, payload: &[u8]) -> CdrResult<PoseMessage> {
    let mut r = CdrReader::new(payload)?;
    let header = header(&mut r)?;
    let child_frame_id = match kind {
        MessageKind::Odometry => Some(r.string()?).filter(|c| !c.is_empty()),
        MessageKind::PoseStamped | MessageKind::PoseWithCovarianceStamped => None,
        other => return Err(format!("{other:?} is not a pose message")),
    };
    Ok(PoseMessage { header, child_frame_id, transform: transform(&mut r)? })
}

/// Writes a header.
fn write_header(w: &mut CdrWriter, header: &Header) {
    w.i32(i32::try_from(header.stamp_ns.div_euclid(1_000_000_000)).unwrap_or(i32::MAX));
    w.u32(u32::try_from(header.stamp_ns.rem_euclid(1_000_000_000)).unwrap_or(0));
    w.string(&header.frame_id);
}

/// Encodes a `sensor_msgs/Image` (the inverse of [`decode_image`]).
pub fn encode_image(img: &Image<'_>) -> Vec<u8> {
    let mut w = CdrWriter::new();
    write_header(&mut w, &img.header);
    w.u32(img.height);
    w.u32(img.width);
    w.string(&img.encoding);
    w.u8(u8::from(img.is_bigendian));
    w.u32(img.step);
    w.bytes(img.data);
    w.finish()
}

/// Encodes a `sensor_msgs/CompressedImage`.
pub fn encode_compressed_image(img: &CompressedImage<'_>) -> Vec<u8> {
    let mut w = CdrWriter::new();
    write_header(&mut w, &img.header);
    w.string(&img.format);
    w.bytes(img.data);
    w.finish()
}

/// Encodes a `sensor_msgs/CameraInfo`: R identity, P = [K | 0], no region of interest.
pub fn encode_camera_info(info: &CameraInfo) -> Vec<u8> {
    let mut w = CdrWriter::new();
    write_header(&mut w, &info.header);
    w.u32(info.height);
    w.u32(info.width);
    w.string(&info.distortion_model);
    w.count(info.d.len());
    info.d.iter().for_each(|v| w.f64(*v));
    let k = info.k;
    let r = [1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0];
    let p = [k[0], k[1], k[2], 0.0, k[3], k[4], k[5], 0.0, k[6], k[7], k[8], 0.0];
    k.iter().chain(r.iter()).chain(p.iter()).for_each(|v| w.f64(*v));
    w.u32(info.binning_x);
    w.u32(info.binning_y);
    (0..4).for_each(|_| w.u32(0));
    w.bool(false);
    w.finish()
}

/// Encodes a `tf2_msgs/TFMessage`.
pub fn encode_tf(transforms: &[TransformStamped]) -> Vec<u8> {
    let mut w = CdrWriter::new();
    w.count(transforms.len());
    for t in transforms {
        write_header(&mut w, &t.header);
        w.string(&t.child_frame_id);
        t.transform.translation.iter().chain(t.transform.rotation_xyzw.iter()).for_each(|v| w.f64(*v));
    }
    w.finish()
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;

    pub(crate) fn header_at(stamp_ns: i64, frame: &str) -> Header {
        Header { stamp_ns, frame_id: frame.to_owned() }
    }

    pub(crate) fn write_header(w: &mut CdrWriter, stamp_ns: i64, frame: &str) {
        super::write_header(w, &header_at(stamp_ns, frame));
    }

    pub(crate) fn image_payload(stamp_ns: i64, w_px: u32, h_px: u32, encoding: &str, data: &[u8]) -> Vec<u8> {
        encode_image(&Image {
            header: header_at(stamp_ns, "camera_color_optical_frame"),
            height: h_px,
            width: w_px,
            encoding: encoding.to_owned(),
            is_bigendian: false,
            step: (data.len() as u32).checked_div(h_px).unwrap_or(0),
            data,
        })
    }

    pub(crate) fn tf_payload(transforms: &[(i64, &str, &str, Transform)]) -> Vec<u8> {
        let all: Vec<TransformStamped> = transforms
            .iter()
            .map(|(stamp, parent, child, t)| TransformStamped {
                header: header_at(*stamp, parent),
                child_frame_id: (*child).to_owned(),
                transform: *t,
            })
            .collect();
        encode_tf(&all)
    }

    pub(crate) fn camera_info_payload(
        stamp_ns: i64,
        w_px: u32,
        h_px: u32,
        k: [f64; 9],
        d: &[f64],
    ) -> Vec<u8> {
        encode_camera_info(&CameraInfo {
            header: header_at(stamp_ns, "camera_color_optical_frame"),
            height: h_px,
            width: w_px,
            distortion_model: "plumb_bob".into(),
            d: d.to_vec(),
            k,
            binning_x: 0,
            binning_y: 0,
        })
    }

    #[test]
    fn an_image_decodes_with_its_header_and_borrowed_pixels() {
        let payload = image_payload(1_700_000_000_100_000_000, 2, 1, "rgb8", &[1, 2, 3, 4, 5, 6]);
        let img = decode_image(&payload).expect("decodes");
        assert_eq!(img.header.stamp_ns, 1_700_000_000_100_000_000);
        assert_eq!(img.header.frame_id, "camera_color_optical_frame");
        assert_eq!((img.width, img.height, img.step), (2, 1, 6));
        assert_eq!(img.encoding, "rgb8");
        assert_eq!(img.data, &[1, 2, 3, 4, 5, 6]);
        assert_eq!(decode_header(&payload).expect("header"), img.header);
    }

    #[test]
    fn tf_camera_info_and_odometry_decode_field_by_field() {
        let t = Transform { translation: [1.0, 2.0, 3.0], rotation_xyzw: [0.0, 0.0, 0.0, 1.0] };
        let tf = decode_tf(&tf_payload(&[(5, "map", "odom", t), (6, "odom", "base_link", t)])).expect("tf");
        assert_eq!(tf.len(), 2);
        assert_eq!((tf[1].header.frame_id.as_str(), tf[1].child_frame_id.as_str()), ("odom", "base_link"));
        assert_eq!(tf[1].transform, t);
        let k = [585.0, 0.0, 320.0, 0.0, 585.0, 240.0, 0.0, 0.0, 1.0];
        let info = decode_camera_info(&camera_info_payload(7, 640, 480, k, &[0.1, 0.0, 0.0, 0.0, 0.0]))
            .expect("info");
        assert_eq!((info.width, info.height, info.k, info.d.len()), (640, 480, k, 5));
        let mut w = CdrWriter::new();
        write_header(&mut w, 9, "map");
        w.string("base_link");
        for v in [1.0, 2.0, 3.0, 0.0, 0.0, 0.0, 1.0] {
            w.f64(v);
        }
        let odom = decode_pose(MessageKind::Odometry, &w.finish()).expect("odometry");
        assert_eq!(odom.child_frame_id.as_deref(), Some("base_link"));
        assert_eq!(odom.transform, t);
    }

    #[test]
    fn type_names_map_to_kinds_in_both_spellings_and_unknown_types_to_none() {
        assert_eq!(MessageKind::of("sensor_msgs/msg/Image"), Some(MessageKind::Image));
        assert_eq!(MessageKind::of("sensor_msgs/CompressedImage"), Some(MessageKind::CompressedImage));
        assert_eq!(MessageKind::of("tf2_msgs/msg/TFMessage"), Some(MessageKind::Tf));
        assert_eq!(MessageKind::of("my_msgs/msg/WeirdDepth"), None);
    }

    #[test]
    fn truncated_payloads_are_errors() {
        let payload = image_payload(1, 2, 1, "rgb8", &[1, 2, 3, 4, 5, 6]);
        for cut in 0..payload.len() {
            assert!(decode_image(&payload[..cut]).is_err(), "cut at {cut}");
        }
    }
}
