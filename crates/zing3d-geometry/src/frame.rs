//! A posed RGB-D frame: what the readers produce and the engine consumes.
//!
//! The type lives here, beside the camera model and poses it is made of, so that the engine can take
//! frames without knowing about dataset readers, and a robot's driver can build one directly.

use std::path::PathBuf;

use ::image::RgbImage;

use crate::image::DepthImage;
use crate::intrinsics::PinholeIntrinsics;
use crate::pose::Pose;

/// A fully loaded frame.
#[derive(Debug, Clone)]
pub struct Frame {
    /// Position in this reader's frame list (after the read options).
    pub index: usize,
    /// The frame's name in the dataset (file stem or number).
    pub name: String,
    /// Index in the dataset's own numbering.
    pub source_index: usize,
    /// Timestamp, seconds, where the format has one.
    pub timestamp_s: Option<f64>,
    /// Colour image, sRGB.
    pub color: RgbImage,
    /// Depth, metres (0 = invalid).
    pub depth: DepthImage,
    /// Intrinsics of the depth image.
    pub intrinsics: PinholeIntrinsics,
    /// Intrinsics of the colour image if it differs in size from the depth image.
    pub color_intrinsics: Option<PinholeIntrinsics>,
    /// Camera-to-world pose, OpenCV camera axes, metres.
    pub world_from_camera: Pose,
    /// Per-pixel instance ids (0 = none), where the dataset has them.
    pub instances: Option<Vec<u32>>,
    /// The colour file, for messages.
    pub color_path: PathBuf,
    /// The depth file, for messages.
    pub depth_path: PathBuf,
}
