//! The bag's options, what it reports, and its frames.

use std::collections::BTreeMap;

use serde::{Deserialize, Serialize};
use zing3d_geometry::{PinholeIntrinsics, Pose};

use crate::container::{Channel, MessageRef};
use crate::msgs::{self, CameraInfo, MessageKind, PoseMessage};
use crate::tf::TfBuffer;

/// How a bag becomes frames. Every field has a default that picks the obvious choice, and fails with
/// the candidates when there is none.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct BagOptions {
    /// The colour topic (`sensor_msgs/Image` or `CompressedImage`).
    pub color_topic: Option<String>,
    /// The depth topic (`16UC1` millimetres, `32FC1` metres, or `compressedDepth`).
    pub depth_topic: Option<String>,
    /// The depth camera's `sensor_msgs/CameraInfo` topic.
    pub camera_info_topic: Option<String>,
    /// The frame poses are given in (default: the first of `map`, `odom`, `world` that the camera connects
    /// to, else the root of the camera's tree).
    pub world_frame: Option<String>,
    /// The camera's frame (default: the depth images' `frame_id`).
    pub camera_frame: Option<String>,
    /// A `nav_msgs/Odometry` or `geometry_msgs/PoseStamped` topic giving poses instead of (or joined
    /// to) TF; used by default when TF does not reach the camera and the bag has one such topic.
    pub pose_topic: Option<String>,
    /// How far apart colour and depth stamps may be to make one frame, milliseconds.
    pub sync_tolerance_ms: f64,
    /// The axes of the camera frame: ROS optical (x right, y down, z forward) or body (x forward,
    /// y left, z up).
    pub camera_axes: CameraAxes,
}

impl Default for BagOptions {
    fn default() -> Self {
        Self {
            color_topic: None,
            depth_topic: None,
            camera_info_topic: None,
            world_frame: None,
            camera_frame: None,
            pose_topic: None,
            sync_tolerance_ms: 20.0,
            camera_axes: CameraAxes::Optical,
        }
    }
}

/// The axes of the camera frame.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum CameraAxes {
    /// REP 103 optical frames (`*_optical_frame`): x right, y down, z forward, as OpenCV.
    Optical,
    /// A body frame: x forward, y left, z up (a `camera_link`).
    Body,
}

/// What a topic is for.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Role {
    /// Colour images.
    Color,
    /// Depth images.
    Depth,
    /// Camera calibration.
    CameraInfo,
    /// Dynamic transforms.
    Tf,
    /// Static transforms.
    TfStatic,
    /// Odometry.
    Odometry,
    /// Stamped poses.
    Pose,
}

/// One topic, as `zing3d inspect` lists it.
#[derive(Debug, Clone, Serialize)]
pub struct TopicInfo {
    /// The topic.
    pub topic: String,
    /// Its message type.
    #[serde(rename = "type")]
    pub type_name: String,
    /// Messages recorded.
    pub count: u64,
    /// Messages per second over the topic's span (none for fewer than two).
    pub rate_hz: Option<f64>,
    /// What zing3d would use it for; none for types it does not read.
    pub role: Option<Role>,
    /// Images: the first message's encoding or format.
    pub encoding: Option<String>,
    /// Raw images and camera infos: the first message's size.
    pub width: Option<u32>,
    /// Height, with `width`.
    pub height: Option<u32>,
    /// The first message's `frame_id`.
    pub frame_id: Option<String>,
}

/// A message in one of the bag's files.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Msg {
    /// Which file.
    pub file: usize,
    /// Where in it.
    pub at: MessageRef,
}

#[derive(Debug, Clone)]
pub(super) struct Stamped {
    pub(super) stamp_ns: i64,
    pub(super) msg: Msg,
}

/// What a channel's messages gave during the scan.
#[derive(Debug, Clone, Default)]
pub(super) struct ChannelData {
    pub(super) channel: Option<Channel>,
    pub(super) kind: Option<MessageKind>,
    pub(super) count: u64,
    pub(super) first_log_ns: u64,
    pub(super) last_log_ns: u64,
    pub(super) first_header: Option<msgs::Header>,
    pub(super) encoding: Option<String>,
    pub(super) size: Option<(u32, u32)>,
    pub(super) images: Vec<Stamped>,
    pub(super) camera_info: Option<CameraInfo>,
    pub(super) camera_info_changes: usize,
    pub(super) poses: Vec<PoseMessage>,
    pub(super) zero_stamps: u64,
    pub(super) decode_errors: u64,
    pub(super) first_decode_error: Option<String>,
}

/// A bag after its one pass: topics, images by stamp, calibration, transforms.
#[derive(Debug)]
pub struct ScannedBag {
    /// Per file and channel id.
    pub(super) channels: BTreeMap<(usize, u16), ChannelData>,
    /// The topics, listed once after the scan.
    pub(super) topics: Vec<TopicInfo>,
    pub(super) tf: TfBuffer,
    /// Container warnings (a cut, damaged chunks).
    pub warnings: Vec<String>,
    /// Whether a file ended before its footer.
    pub truncated: bool,
    /// Messages in all files.
    pub messages: u64,
}

/// A frame of the bag: matched colour and depth messages and the camera's pose.
#[derive(Debug, Clone)]
pub struct BagFrame {
    /// The depth image's stamp, nanoseconds (the pose's time).
    pub stamp_ns: i64,
    /// The colour image's stamp.
    pub color_stamp_ns: i64,
    /// The colour message.
    pub color: Msg,
    /// The depth message.
    pub depth: Msg,
    /// The camera's pose, OpenCV axes.
    pub world_from_camera: Pose,
}

/// What was chosen, and what it gave.
#[derive(Debug, Clone, Serialize)]
pub struct Selection {
    /// The colour topic.
    pub color_topic: String,
    /// The depth topic.
    pub depth_topic: String,
    /// The depth camera's calibration topic.
    pub depth_info_topic: String,
    /// The colour camera's calibration topic, when the colour images have their own.
    pub color_info_topic: Option<String>,
    /// Poses come from TF, or TF joined by this topic.
    pub pose_topic: Option<String>,
    /// The world frame.
    pub world_frame: String,
    /// The camera frame.
    pub camera_frame: String,
    /// Colour messages with no depth within the tolerance.
    pub unmatched_color: usize,
    /// Depth messages no colour message took.
    pub unmatched_depth: usize,
    /// Matched pairs dropped for want of a pose.
    pub no_pose: usize,
    /// Why the first of them had none.
    pub first_no_pose: Option<String>,
}

/// A bag as frames, ready to load.
#[derive(Debug)]
pub struct BagFrames {
    /// The frames in time order.
    pub frames: Vec<BagFrame>,
    /// Depth intrinsics.
    pub intrinsics: PinholeIntrinsics,
    /// Colour intrinsics when the colour images differ from the depth images.
    pub color_intrinsics: Option<PinholeIntrinsics>,
    /// What was chosen and dropped.
    pub selection: Selection,
    /// Warnings: guesses, distortion ignored, container problems.
    pub warnings: Vec<String>,
    pub(super) color_kind: MessageKind,
    pub(super) depth_kind: MessageKind,
    pub(super) color_topic: String,
    pub(super) depth_topic: String,
}
