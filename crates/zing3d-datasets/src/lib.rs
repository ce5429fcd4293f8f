//! Readers for posed RGB-D datasets in their native layouts.
//!
//! # Concepts
//! A dataset is a folder (or manifest file) holding frames: a colour image, a depth image, a pose and the
//! camera intrinsics. [`open`] detects the layout, indexes the frames without decoding any image, applies
//! [`ReadOptions`] (stride, start/end, max frames, lenient reading) and returns a [`Dataset`] whose
//! [`Dataset::load`] decodes one [`Frame`] at a time: depth in metres, intrinsics of the depth image, a
//! `world_from_camera` pose in OpenCV camera axes, and the frame's file names for messages.
//!
//! Formats (one module each): Replica (NICE-SLAM), 7-Scenes/3DMatch, Open3D/Redwood/ICL-NUIM, TUM RGB-D,
//! ScanNet, habitat-sim dumps, ROS 2 bags (rosbag2 MCAP), and zing3d's manifest. Axis conventions and units are converted here, at
//! the edge, so everything downstream sees one convention.
//!
//! # Implementation
//! Each format module only builds a [`DatasetIndex`]; decoding, size checks and skipping are shared in
//! `dataset.rs`. Errors name the file and frame; nothing panics on bad input.
#![deny(missing_docs)]

mod confine;
mod dataset;
mod error;
mod habitat;
mod manifest;
mod npy;
mod open3d;
mod replica;
mod rosbag;
mod scannet;
mod seven_scenes;
mod text;
mod tum;

use std::path::Path;

pub use dataset::{
    ColorEncoding, DEFAULT_MAX_IMAGE_DIMENSION, Dataset, DatasetFormat, DatasetIndex, DepthEncoding, Frame,
    FrameEntry, ImageLimits, ReadOptions, SelectedFrame, SkippedFrame, decode_color, decode_depth,
    estimate_world_up, load_color, load_depth, load_instances,
};
pub use error::{DatasetError, Result};
pub use habitat::{DEFAULT_HFOV_DEG, SENSOR_HEIGHT_M};
pub use manifest::{
    MANIFEST_FORMAT, MANIFEST_VERSION, Manifest, ManifestCamera, ManifestFrame, parse_manifest, read_manifest,
};
pub use npy::{NpyArray, NpyData, parse_npy, read_npy};
pub use open3d::{parse_trajectory_log, parse_trajectory_log_text};
pub use rosbag::{BagInspection, FrameStore, inspect_bag};
pub use tum::{MAX_ASSOCIATION_GAP_S, parse_tum_groundtruth, pose_at};
pub use zing3d_ros::{BagOptions, CameraAxes};

/// Detects a folder's layout; `None` if no reader recognises it.
pub fn detect(path: &Path) -> Option<DatasetFormat> {
    DatasetFormat::ALL.into_iter().find(|f| detects(*f, path))
}

fn detects(format: DatasetFormat, path: &Path) -> bool {
    match format {
        DatasetFormat::Replica => replica::detect(path),
        DatasetFormat::SevenScenes => seven_scenes::detect(path),
        DatasetFormat::Open3d => open3d::detect(path),
        DatasetFormat::Tum => tum::detect(path),
        DatasetFormat::Scannet => scannet::detect(path),
        DatasetFormat::Habitat => habitat::detect(path),
        DatasetFormat::Manifest => manifest::detect(path),
        DatasetFormat::Rosbag => rosbag::detect(path),
    }
}

/// Indexes a dataset of a known format.
pub fn index(path: &Path, format: DatasetFormat) -> Result<DatasetIndex> {
    if !path.exists() {
        return Err(DatasetError::Missing { path: path.into(), what: "dataset".into() });
    }
    match format {
        DatasetFormat::Replica => replica::index(path),
        DatasetFormat::SevenScenes => seven_scenes::index(path),
        DatasetFormat::Open3d => open3d::index(path),
        DatasetFormat::Tum => tum::index(path),
        DatasetFormat::Scannet => scannet::index(path),
        DatasetFormat::Habitat => habitat::index(path),
        DatasetFormat::Manifest => manifest::index(path),
        DatasetFormat::Rosbag => rosbag::index(path, &BagOptions::default()),
    }
}

/// Opens a dataset, detecting its layout (every file read inside [`ReadOptions::confine_to`], when
/// set).
pub fn open(path: &Path, options: &ReadOptions) -> Result<Dataset> {
    if !path.exists() {
        return Err(DatasetError::Missing { path: path.into(), what: "dataset".into() });
    }
    let format = confined(options, || confine::checked(path).map(|p| detect(&p)))?.ok_or_else(|| {
        DatasetError::NotDetected {
            path: path.into(),
            tried: DatasetFormat::ALL.iter().map(|f| f.name()).collect::<Vec<_>>().join(", "),
        }
    })?;
    open_as(path, format, options)
}

/// Opens a dataset of a given format (every file read inside [`ReadOptions::confine_to`], when set).
pub fn open_as(path: &Path, format: DatasetFormat, options: &ReadOptions) -> Result<Dataset> {
    confined(options, || {
        let path = confine::checked(path)?;
        let index = match format {
            DatasetFormat::Rosbag => rosbag::index(&path, &options.bag)?,
            _ => index(&path, format)?,
        };
        Dataset::from_index(index, options)
    })
}

/// Runs `f` with this thread's reads confined as `options` say.
fn confined<T>(options: &ReadOptions, f: impl FnOnce() -> Result<T>) -> Result<T> {
    let root = options.confine_to.as_deref().map(confine::canonical_root).transpose()?;
    confine::within(root.as_deref(), f)
}
