//! ROS 2 bags in, markers out.
//!
//! # Concepts
//! A rosbag2 recording in MCAP holds topics of CDR messages. [`scan_bag`] walks its files once, a
//! chunk at a time (a bag larger than memory is streamed), keeping each image's header and location,
//! the camera infos and every transform; [`ScannedBag::topics`] lists what it found (what
//! `zing3d inspect` prints), and [`ScannedBag::frames`] chooses colour, depth and calibration topics
//! ([`BagOptions`]), matches colour to depth by sensor stamp and looks each frame's
//! `world_from_camera` up in the TF tree ([`TfBuffer`]: static and dynamic edges, interpolated in
//! time). [`BagReader`] then reads a frame's images on demand. [`write_markers`] writes a scene as
//! `visualization_msgs/MarkerArray` for Foxglove and RViz.
//!
//! # Implementation
//! The container is the `mcap` crate's records, walked here so that each message's place is known;
//! the messages are decoded by fixed CDR readers ([`cdr`], [`msgs`]) that check every length before
//! use. No file is opened here: callers hand in readers and take bytes.
#![deny(missing_docs)]

mod bag;
pub mod cdr;
mod container;
mod error;
mod image;
mod markers;
pub mod msgs;
mod tf;

pub use bag::{
    BagFrame, BagFrames, BagOptions, BagReader, CameraAxes, Msg, Role, ScannedBag, Selection, TopicInfo,
    scan_bag,
};
pub use container::{Channel, Location, MAX_RECORD_BYTES, MessageReader, MessageRef, ScanSummary, scan};
pub use error::{Result, RosError};
pub use image::{
    ColorPixels, DepthPixels, color_from_image, color_of_compressed, depth_from_compressed, depth_from_image,
    depth_from_png_values,
};
pub use markers::{
    GRAPH_TOPIC, MARKERS_TOPIC, MarkerBox, MarkerDoorway, MarkerLine, MarkerRoom, MarkerScene, write_markers,
};
pub use tf::{LookupError, TfBuffer};

/// Whether bytes start like an MCAP file.
pub fn is_mcap(head: &[u8]) -> bool {
    head.starts_with(mcap::MAGIC)
}
