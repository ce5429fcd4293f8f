//! The format-independent part of every reader: the frame index, read options, frame loading.
//!
//! Each format module only *indexes* its layout into a [`DatasetIndex`] (file names, poses, intrinsics,
//! depth encoding). Decoding images, checking sizes, applying stride/start/end and lenient skipping
//! happen here, once, for all formats.

use std::path::{Path, PathBuf};

use image::RgbImage;
use serde::{Deserialize, Serialize};
/// The frame type is the geometry crate's, so that the engine takes frames without knowing readers.
pub use zing3d_geometry::Frame;
use zing3d_geometry::{DepthImage, PinholeIntrinsics, Pose, WorldUp};

use crate::error::{DatasetError, Result, io_err};
use crate::npy::{NpyData, parse_npy, read_npy};
pub(crate) use crate::text::{list_files, parse_floats, read_k_matrix, read_pose_file, read_text};

/// The dataset layouts zing3d reads.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum DatasetFormat {
    /// Replica as rendered by NICE-SLAM (`cam_params.json`, `results/`, `traj.txt`).
    Replica,
    /// 7-Scenes / 3DMatch / tsdf-fusion per-frame files (`frame-XXXXXX.color.*`, `.depth.png`, `.pose.txt`).
    SevenScenes,
    /// Open3D / Redwood / ICL-NUIM (`image|color/`, `depth/`, `trajectory.log`).
    Open3d,
    /// TUM RGB-D (`rgb.txt`, `depth.txt`, `groundtruth.txt`).
    Tum,
    /// ScanNet export (`color/`, `depth/`, `pose/`, `intrinsic/`).
    Scannet,
    /// habitat-sim sensor dumps (`*-color_sensor.npy`, `*-depth_sensor.npy`, `*-state.json`).
    Habitat,
    /// zing3d's documented generic manifest (JSON or TOML).
    Manifest,
    /// A ROS 2 bag: one rosbag2 MCAP file, or a rosbag2 folder (`metadata.yaml` and its `.mcap` files).
    Rosbag,
}

impl DatasetFormat {
    /// Every format, in the order auto-detection tries them.
    pub const ALL: [DatasetFormat; 8] = [
        Self::Rosbag,
        Self::Manifest,
        Self::Replica,
        Self::Scannet,
        Self::Tum,
        Self::Habitat,
        Self::SevenScenes,
        Self::Open3d,
    ];

    /// The format's short name, as accepted by `--format`.
    pub fn name(self) -> &'static str {
        match self {
            Self::Replica => "replica",
            Self::SevenScenes => "7scenes",
            Self::Open3d => "open3d",
            Self::Tum => "tum",
            Self::Scannet => "scannet",
            Self::Habitat => "habitat",
            Self::Manifest => "manifest",
            Self::Rosbag => "rosbag",
        }
    }

    /// Other names accepted for the layout (`redwood`, `icl`, `3dmatch`, ...).
    pub fn aliases(self) -> &'static [&'static str] {
        match self {
            Self::Replica => &["nice-slam"],
            Self::SevenScenes => &["7-scenes", "seven-scenes", "3dmatch", "tsdf-fusion"],
            Self::Open3d => &["redwood", "icl", "icl-nuim"],
            Self::Tum => &["tum-rgbd"],
            Self::Scannet => &[],
            Self::Habitat => &["habitat-sim"],
            Self::Manifest => &[],
            Self::Rosbag => &["mcap", "rosbag2", "ros2"],
        }
    }

    /// Parses a short name or an alias, ignoring case.
    pub fn from_name(name: &str) -> Option<Self> {
        let name = name.to_ascii_lowercase();
        Self::ALL.into_iter().find(|f| f.name() == name || f.aliases().contains(&name.as_str()))
    }
}

impl std::fmt::Display for DatasetFormat {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

/// Which frames to read, and how to treat bad ones. Options apply in the order start/end, stride,
/// max frames, all in the dataset's own frame numbering.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct ReadOptions {
    /// Read every n-th frame (1 = all).
    pub stride: usize,
    /// First frame (position in the dataset's frame list), inclusive.
    pub start: usize,
    /// Last frame, exclusive; `None` = to the end.
    pub end: Option<usize>,
    /// At most this many frames; `None` = no limit.
    pub max_frames: Option<usize>,
    /// Skip bad frames with a warning instead of failing.
    pub lenient: bool,
    /// Largest image accepted; bigger ones are rejected before their pixels are allocated.
    pub limits: ImageLimits,
    /// A folder every file the dataset reads must lie in once links and `..` are resolved (a
    /// manifest's frames, a linked image, a calibration file); a file outside it is refused
    /// ([`DatasetError::Outside`]). `zing3d serve --datasets ROOT` sets `ROOT`. `None`: files are
    /// read wherever they are.
    pub confine_to: Option<PathBuf>,
    /// How a ROS 2 bag becomes frames (topics, frames, synchronisation); other layouts ignore it.
    pub bag: zing3d_ros::BagOptions,
}

impl Default for ReadOptions {
    fn default() -> Self {
        Self {
            stride: 1,
            start: 0,
            end: None,
            max_frames: None,
            lenient: false,
            limits: ImageLimits::default(),
            confine_to: None,
            bag: zing3d_ros::BagOptions::default(),
        }
    }
}

/// Bounds on a decoded image, checked from its header before any pixel is allocated.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(default)]
pub struct ImageLimits {
    /// Largest width or height, pixels.
    pub max_dimension: u32,
    /// Most bytes the decoder may allocate for one image.
    pub max_alloc_bytes: u64,
}

/// Default of [`ImageLimits::max_dimension`]: well above every RGB-D sensor (ScanNet's colour is
/// 1296 px wide), small enough that one 16-bit image stays under 128 MiB.
pub const DEFAULT_MAX_IMAGE_DIMENSION: u32 = 8192;

impl Default for ImageLimits {
    fn default() -> Self {
        Self { max_dimension: DEFAULT_MAX_IMAGE_DIMENSION, max_alloc_bytes: 256 << 20 }
    }
}

impl ImageLimits {
    pub(crate) fn check(&self, width: usize, height: usize) -> std::result::Result<(), String> {
        let max = self.max_dimension as usize;
        if width > max || height > max {
            return Err(format!(
                "image is {width}x{height}, larger than the limit of {max} px a side (--max-image-dimension)"
            ));
        }
        Ok(())
    }

    fn decoder_limits(&self) -> image::Limits {
        let mut l = image::Limits::default();
        l.max_image_width = Some(self.max_dimension);
        l.max_image_height = Some(self.max_dimension);
        l.max_alloc = Some(self.max_alloc_bytes);
        l
    }
}

impl ReadOptions {
    /// Checks the options.
    pub fn validate(&self) -> Result<()> {
        if self.stride == 0 {
            return Err(DatasetError::Options("stride must be at least 1".into()));
        }
        if let Some(end) = self.end
            && end <= self.start
        {
            return Err(DatasetError::Options(format!("end {end} must be after start {}", self.start)));
        }
        if self.max_frames == Some(0) {
            return Err(DatasetError::Options("max frames must be at least 1".into()));
        }
        if self.limits.max_dimension == 0 {
            return Err(DatasetError::Options("the image size limit must be at least 1 px".into()));
        }
        Ok(())
    }
}

/// How a format stores depth.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum DepthEncoding {
    /// A 16-bit PNG (or other integer image): `metres = raw / units_per_metre`; 0 and `invalid` are holes.
    Integer {
        /// Raw units per metre (1000 for millimetres, 5000 for TUM, 6553.5 for Replica).
        units_per_metre: f32,
        /// A second sentinel for "no depth" (65535 in 7-Scenes).
        invalid: Option<u16>,
    },
    /// A `.npy` array: float arrays are metres, integer arrays are divided by `units_per_metre`.
    Npy {
        /// Raw units per metre for integer arrays.
        units_per_metre: f32,
    },
}

/// How a format stores colour.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ColorEncoding {
    /// A JPEG or PNG file (grey and RGBA are converted to RGB).
    ImageFile,
    /// A `.npy` array of `uint8`, H x W x 3 or 4.
    Npy,
}

/// One frame of the index: where its files are and its pose; nothing decoded yet.
#[derive(Debug, Clone)]
pub struct FrameEntry {
    /// The frame's name: its file stem or number as the dataset writes it (e.g. `00005`).
    pub name: String,
    /// Index in the dataset's own numbering (line of the trajectory, number in the file name).
    pub source_index: usize,
    /// Timestamp, seconds, where the format has one.
    pub timestamp_s: Option<f64>,
    /// Colour file.
    pub color_path: PathBuf,
    /// Depth file.
    pub depth_path: PathBuf,
    /// Per-pixel instance ids, where the format has them.
    pub instance_path: Option<PathBuf>,
    /// The pose, or why it could not be read.
    pub pose: std::result::Result<Pose, String>,
}

/// What a format module produces: everything needed to load frames.
#[derive(Debug, Clone)]
pub struct DatasetIndex {
    /// The layout.
    pub format: DatasetFormat,
    /// The directory (or manifest file) the dataset was opened from.
    pub root: PathBuf,
    /// All frames, in order.
    pub entries: Vec<FrameEntry>,
    /// Intrinsics of the depth image.
    pub intrinsics: PinholeIntrinsics,
    /// Intrinsics of the colour image when it differs from the depth image (ScanNet).
    pub color_intrinsics: Option<PinholeIntrinsics>,
    /// Depth storage.
    pub depth: DepthEncoding,
    /// Colour storage.
    pub color: ColorEncoding,
    /// The world's up direction, if the format defines it (otherwise estimated from the poses).
    pub world_up: Option<WorldUp>,
    /// Frames with unusable poses are dropped with a warning even in strict mode (ScanNet marks lost
    /// tracking with `-inf` poses).
    pub skip_bad_poses: bool,
    /// Warnings raised while indexing.
    pub warnings: Vec<String>,
    /// Where frames' images come from when they are not files of their own (a bag's messages).
    pub store: Option<std::sync::Arc<dyn crate::rosbag::FrameStore>>,
}

/// A selected frame the index could not use (a missing colour or depth file, a non-finite or
/// non-rigid pose), skipped because the dataset is read leniently. It keeps its place in the
/// selection ([`Dataset::selection`]), so it leaves a gap in its chunk instead of shifting the
/// frames after it.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct SkippedFrame {
    /// The frame's name, as the dataset writes it.
    pub name: String,
    /// Index in the dataset's own numbering.
    pub source_index: usize,
    /// The file the reason concerns (the depth file when it is the pose).
    pub path: PathBuf,
    /// Why the frame cannot be used.
    pub reason: String,
}

impl std::fmt::Display for SkippedFrame {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "frame {} ({}): {}", self.source_index, self.path.display(), self.reason)
    }
}

/// One place of the selection (the frames the read options chose, in order).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SelectedFrame<'a> {
    /// A frame of the index: the argument of [`Dataset::load`].
    Indexed(usize),
    /// A frame skipped while indexing (lenient reading): a gap.
    Skipped(&'a SkippedFrame),
}

/// A place of the selection, as the dataset keeps it.
#[derive(Debug, Clone)]
enum Slot {
    Indexed(usize),
    Skipped(SkippedFrame),
}

/// An opened dataset: an index of frames, loaded on demand.
#[derive(Debug, Clone)]
pub struct Dataset {
    index: DatasetIndex,
    /// The selection in order: indexed frames and the gaps lenient skips left.
    selection: Vec<Slot>,
    world_up: WorldUp,
    lenient: bool,
    limits: ImageLimits,
    /// The canonical folder frames are read from ([`ReadOptions::confine_to`]).
    confine_to: Option<PathBuf>,
}

impl Dataset {
    /// Applies the read options to an index and checks poses.
    pub fn from_index(mut index: DatasetIndex, options: &ReadOptions) -> Result<Self> {
        options.validate()?;
        let confine_to = options.confine_to.as_deref().map(crate::confine::canonical_root).transpose()?;
        let total = index.entries.len();
        let end = options.end.unwrap_or(total).min(total);
        let mut selected: Vec<FrameEntry> = index
            .entries
            .drain(..)
            .enumerate()
            .filter(|(i, _)| {
                *i >= options.start && *i < end && (i - options.start).is_multiple_of(options.stride)
            })
            .map(|(_, e)| e)
            .collect();
        let mut kept = Vec::with_capacity(selected.len());
        let mut selection = Vec::with_capacity(selected.len());
        for e in selected.drain(..) {
            if let Err(reason) = &e.pose {
                let skipped = SkippedFrame {
                    name: e.name.clone(),
                    source_index: e.source_index,
                    path: e.depth_path.clone(),
                    reason: reason.clone(),
                };
                if index.skip_bad_poses {
                    // Lost tracking, as the format marks it: not a frame of the sequence (no gap).
                    tracing::warn!("skipping {skipped}");
                    index.warnings.push(format!("skipped {skipped}"));
                    continue;
                }
                if !options.lenient {
                    return Err(DatasetError::BadFrame {
                        frame: e.source_index,
                        path: e.depth_path.clone(),
                        message: reason.clone(),
                    });
                }
                tracing::warn!("skipping {skipped}");
                selection.push(Slot::Skipped(skipped));
            } else {
                selection.push(Slot::Indexed(kept.len()));
                kept.push(e);
            }
            if options.max_frames.is_some_and(|m| selection.len() >= m) {
                break;
            }
        }
        if kept.is_empty() {
            return Err(DatasetError::Empty {
                path: index.root.clone(),
                reason: if total == 0 {
                    "the layout lists no frames".into()
                } else {
                    format!("{total} frames before the read options")
                },
            });
        }
        if let Some(root) = &confine_to {
            // Every file a selected frame names, before any is read: a dataset that reaches out of its
            // folder is refused whole, lenient or not.
            for e in &kept {
                let files = [Some(&e.color_path), Some(&e.depth_path), e.instance_path.as_ref()];
                for path in files.into_iter().flatten() {
                    crate::confine::inside(root, path)?;
                }
            }
        }
        index.entries = kept;
        let world_up = match index.world_up {
            Some(up) => up,
            None => {
                let poses: Vec<Pose> = index.entries.iter().filter_map(|e| e.pose.clone().ok()).collect();
                estimate_world_up(&poses)
            }
        };
        Ok(Self { index, selection, world_up, lenient: options.lenient, limits: options.limits, confine_to })
    }

    /// The layout.
    pub fn format(&self) -> DatasetFormat {
        self.index.format
    }
    /// Where the dataset was opened from.
    pub fn root(&self) -> &Path {
        &self.index.root
    }
    /// Number of frames to load (after the read options; frames skipped while indexing not counted).
    pub fn len(&self) -> usize {
        self.index.entries.len()
    }
    /// Whether there are no frames (never true for an opened dataset).
    pub fn is_empty(&self) -> bool {
        self.index.entries.is_empty()
    }
    /// Intrinsics of the depth images.
    pub fn intrinsics(&self) -> &PinholeIntrinsics {
        &self.index.intrinsics
    }
    /// Intrinsics of the colour images when they differ from the depth images.
    pub fn color_intrinsics(&self) -> Option<&PinholeIntrinsics> {
        self.index.color_intrinsics.as_ref()
    }
    /// The world's up direction (from the format, or estimated from the poses).
    pub fn world_up(&self) -> WorldUp {
        self.world_up
    }
    /// Warnings raised while opening (guessed settings, frames the format marks as lost tracking).
    /// Frames skipped because of lenient reading are in [`Dataset::skipped`].
    pub fn warnings(&self) -> &[String] {
        &self.index.warnings
    }
    /// The selected frames in order, the gaps of frames skipped while indexing included: what a
    /// build cuts into chunks, so that a skipped frame leaves a gap in its chunk.
    pub fn selection(&self) -> Vec<SelectedFrame<'_>> {
        self.selection
            .iter()
            .map(|s| match s {
                Slot::Indexed(i) => SelectedFrame::Indexed(*i),
                Slot::Skipped(f) => SelectedFrame::Skipped(f),
            })
            .collect()
    }
    /// The frames skipped while indexing (lenient reading), in order.
    pub fn skipped(&self) -> impl Iterator<Item = &SkippedFrame> + '_ {
        self.selection.iter().filter_map(|s| match s {
            Slot::Skipped(f) => Some(f),
            Slot::Indexed(_) => None,
        })
    }
    /// How the depth files store depth (units per metre, sentinels), for callers that decode them
    /// themselves.
    pub fn depth_encoding(&self) -> DepthEncoding {
        self.index.depth
    }
    /// The index entries (names, files, poses) without decoding any image.
    pub fn entries(&self) -> &[FrameEntry] {
        &self.index.entries
    }
    /// What a bag's reader chose and dropped (topics, frames, unmatched colour and depth, pairs without
    /// a pose); `None` for layouts of image files.
    pub fn source_report(&self) -> Option<serde_json::Value> {
        self.index.store.as_ref().map(|s| s.report())
    }
    /// Every frame's pose, in order.
    pub fn poses(&self) -> Vec<Pose> {
        self.index.entries.iter().filter_map(|e| e.pose.clone().ok()).collect()
    }
    /// Total camera path length, metres.
    pub fn path_length_m(&self) -> f64 {
        self.poses().windows(2).map(|w| (w[1].translation.vector - w[0].translation.vector).norm()).sum()
    }

    /// Loads and checks frame `i` (its files read inside [`ReadOptions::confine_to`], when set).
    pub fn load(&self, i: usize) -> Result<Frame> {
        crate::confine::within(self.confine_to.as_deref(), || self.load_unscoped(i))
    }

    fn load_unscoped(&self, i: usize) -> Result<Frame> {
        let e = self.index.entries.get(i).ok_or_else(|| {
            DatasetError::Options(format!("frame {i} requested but the dataset has {}", self.len()))
        })?;
        let world_from_camera = e.pose.clone().map_err(|message| DatasetError::BadFrame {
            frame: e.source_index,
            path: e.depth_path.clone(),
            message,
        })?;
        let k = self.index.intrinsics;
        let (depth, (color, suspicious)) = match &self.index.store {
            Some(store) => store.load(e, &self.limits)?,
            None => (
                load_depth_limited(&e.depth_path, self.index.depth, &self.limits)?,
                load_color_limited(&e.color_path, self.index.color, &self.limits)?,
            ),
        };
        if (depth.width(), depth.height()) != (k.width, k.height) {
            return Err(DatasetError::BadFrame {
                frame: e.source_index,
                path: e.depth_path.clone(),
                message: format!(
                    "depth is {}x{}, the dataset's intrinsics are for {}x{}",
                    depth.width(),
                    depth.height(),
                    k.width,
                    k.height
                ),
            });
        }
        if let Some(message) = suspicious {
            // A damaged image decodes to made-up pixels (a truncated JPEG's lower part is grey): the VLM
            // would describe them, so the frame counts as corrupt (skipped when lenient).
            return Err(DatasetError::BadFrame {
                frame: e.source_index,
                path: e.color_path.clone(),
                message,
            });
        }
        let expected = self.index.color_intrinsics.map_or((k.width, k.height), |c| (c.width, c.height));
        if color.dimensions() != expected {
            return Err(DatasetError::BadFrame {
                frame: e.source_index,
                path: e.color_path.clone(),
                message: format!(
                    "colour is {}x{}, expected {}x{}",
                    color.width(),
                    color.height(),
                    expected.0,
                    expected.1
                ),
            });
        }
        let instances = match &e.instance_path {
            Some(p) => Some(load_instances_limited(p, k.width, k.height, e.source_index, &self.limits)?),
            None => None,
        };
        Ok(Frame {
            index: i,
            name: e.name.clone(),
            source_index: e.source_index,
            timestamp_s: e.timestamp_s,
            color,
            depth,
            intrinsics: k,
            color_intrinsics: self.index.color_intrinsics,
            world_from_camera,
            instances,
            color_path: e.color_path.clone(),
            depth_path: e.depth_path.clone(),
        })
    }

    /// Iterates over the frames in order. In lenient mode frames that fail to load are skipped, each with a
    /// logged warning; otherwise each error is yielded in its frame's place and iteration goes on.
    pub fn frames(&self) -> impl Iterator<Item = Result<Frame>> + '_ {
        let lenient = self.lenient;
        (0..self.len()).filter_map(move |i| match self.load(i) {
            Ok(f) => Some(Ok(f)),
            Err(e) if lenient => {
                tracing::warn!("skipping frame: {e}");
                None
            }
            Err(e) => Some(Err(e)),
        })
    }

    /// Whether the dataset was opened in lenient mode.
    pub fn is_lenient(&self) -> bool {
        self.lenient
    }
}

/// Decodes image bytes of any supported format (detected from the bytes), within `limits`.
///
/// The decoders are third-party code and not all of them are panic-free on malformed data (zune-jpeg
/// 0.5.15 unwraps inside its AVX2 IDCT on a crafted JPEG, found by the `color_image` fuzz target): a
/// panic while decoding is this file's error, not the end of the run.
pub(crate) fn decode_image_bytes(
    bytes: &[u8],
    limits: &ImageLimits,
) -> std::result::Result<image::DynamicImage, String> {
    std::panic::catch_unwind(|| decode_image_unguarded(bytes, limits))
        .unwrap_or_else(|_| Err("the image decoder failed on malformed data (it panicked)".into()))
}

fn decode_image_unguarded(
    bytes: &[u8],
    limits: &ImageLimits,
) -> std::result::Result<image::DynamicImage, String> {
    let mut reader = image::ImageReader::new(std::io::Cursor::new(bytes))
        .with_guessed_format()
        .map_err(|e| e.to_string())?;
    reader.limits(limits.decoder_limits());
    reader.decode().map_err(|e| e.to_string())
}

fn read_bytes(path: &Path) -> Result<Vec<u8>> {
    std::fs::read(crate::confine::checked(path)?).map_err(io_err(path))
}

/// Decodes depth bytes into metres (16-bit single-channel image, or `.npy`), within `limits`; the error is
/// a message (the caller adds the file name).
pub fn decode_depth(
    bytes: &[u8],
    encoding: DepthEncoding,
    limits: &ImageLimits,
) -> std::result::Result<DepthImage, String> {
    match encoding {
        DepthEncoding::Integer { units_per_metre, invalid } => {
            let luma = match decode_image_bytes(bytes, limits)? {
                image::DynamicImage::ImageLuma16(l) => l,
                other => {
                    return Err(format!(
                        "depth must be a 16-bit single-channel image, found {:?}",
                        other.color()
                    ));
                }
            };
            let (w, h) = luma.dimensions();
            DepthImage::from_raw_u16(w, h, luma.as_raw(), units_per_metre, invalid).map_err(|e| e.to_string())
        }
        DepthEncoding::Npy { units_per_metre } => {
            let a = parse_npy(bytes)?;
            let (w, h) = a.shape_2d()?;
            limits.check(w, h)?;
            let metres = match &a.data {
                NpyData::F32(v) => v.clone(),
                NpyData::F64(_) => a.to_f32(),
                _ => a.to_f32().into_iter().map(|v| v / units_per_metre).collect(),
            };
            DepthImage::from_metres(w as u32, h as u32, metres).map_err(|e| e.to_string())
        }
    }
}

/// Decodes a depth file into metres, with the default [`ImageLimits`].
pub fn load_depth(path: &Path, encoding: DepthEncoding) -> Result<DepthImage> {
    load_depth_limited(path, encoding, &ImageLimits::default())
}

fn load_depth_limited(path: &Path, encoding: DepthEncoding, limits: &ImageLimits) -> Result<DepthImage> {
    decode_depth(&read_bytes(path)?, encoding, limits)
        .map_err(|message| DatasetError::Image { path: path.to_path_buf(), message })
}

/// JPEG's end-of-image marker.
const JPEG_EOI: [u8; 2] = [0xFF, 0xD9];

/// Why JPEG bytes look damaged even though they decoded: no end-of-image marker (a truncated file, whose
/// missing part the decoder fills with grey). Trailing zero or whitespace padding is allowed.
fn jpeg_damage(bytes: &[u8]) -> Option<String> {
    if !bytes.starts_with(&[0xFF, 0xD8]) {
        return None;
    }
    let end = bytes.iter().rposition(|&b| b != 0 && !b.is_ascii_whitespace()).map_or(0, |i| i + 1);
    (!bytes[..end].ends_with(&JPEG_EOI))
        .then(|| "truncated JPEG: the file ends without an end-of-image marker".to_string())
}

/// Decodes colour bytes into 8-bit RGB (any supported image format, or a `uint8` `.npy`), within
/// `limits`. Besides the image it returns why the bytes look damaged though they decoded (a truncated
/// JPEG), if they do; the error is a message (the caller adds the file name).
pub fn decode_color(
    bytes: &[u8],
    encoding: ColorEncoding,
    limits: &ImageLimits,
) -> std::result::Result<(RgbImage, Option<String>), String> {
    match encoding {
        ColorEncoding::ImageFile => {
            let rgb = into_rgb8(decode_image_bytes(bytes, limits)?);
            Ok((rgb, jpeg_damage(bytes)))
        }
        ColorEncoding::Npy => {
            let a = parse_npy(bytes)?;
            let NpyData::U8(v) = &a.data else {
                return Err("colour .npy must be uint8".into());
            };
            let (h, w, c) = match a.shape.as_slice() {
                [h, w, c] if *c == 3 || *c == 4 => (*h, *w, *c),
                s => return Err(format!("colour .npy must be H x W x 3 or 4, got {s:?}")),
            };
            limits.check(w, h)?;
            let rgb: Vec<u8> = v.chunks_exact(c).flat_map(|p| [p[0], p[1], p[2]]).collect();
            let image = RgbImage::from_raw(w as u32, h as u32, rgb).ok_or("inconsistent colour buffer")?;
            Ok((image, None))
        }
    }
}

/// 8-bit RGB from any decoded image. The 8-bit grey and alpha layouts are widened or stripped
/// directly; `image`'s own conversion takes them through `f32` per channel, which was a quarter
/// of the decode time of a greyscale JPEG. Other layouts go through `image`.
fn into_rgb8(decoded: image::DynamicImage) -> RgbImage {
    use image::DynamicImage as D;
    let (w, h) = (decoded.width(), decoded.height());
    let rgb: Vec<u8> = match decoded {
        D::ImageRgb8(rgb) => return rgb,
        D::ImageLuma8(g) => g.as_raw().iter().flat_map(|&v| [v, v, v]).collect(),
        D::ImageLumaA8(ga) => ga.as_raw().chunks_exact(2).flat_map(|p| [p[0], p[0], p[0]]).collect(),
        D::ImageRgba8(rgba) => rgba.as_raw().chunks_exact(4).flat_map(|p| [p[0], p[1], p[2]]).collect(),
        other => return other.to_rgb8(),
    };
    RgbImage::from_raw(w, h, rgb).expect("an image buffer of width x height pixels")
}

/// Decodes a colour file into 8-bit RGB, with the default [`ImageLimits`]; a damaged file that still
/// decodes (a truncated JPEG) is an error.
pub fn load_color(path: &Path, encoding: ColorEncoding) -> Result<RgbImage> {
    match load_color_limited(path, encoding, &ImageLimits::default())? {
        (rgb, None) => Ok(rgb),
        (_, Some(message)) => Err(DatasetError::Image { path: path.to_path_buf(), message }),
    }
}

fn load_color_limited(
    path: &Path,
    encoding: ColorEncoding,
    limits: &ImageLimits,
) -> Result<(RgbImage, Option<String>)> {
    decode_color(&read_bytes(path)?, encoding, limits)
        .map_err(|message| DatasetError::Image { path: path.to_path_buf(), message })
}

/// Decodes an instance-id image (16- or 8-bit PNG, or an integer `.npy`) of `width` x `height`;
/// `frame` names the frame in errors.
pub fn load_instances(path: &Path, width: u32, height: u32, frame: usize) -> Result<Vec<u32>> {
    load_instances_limited(path, width, height, frame, &ImageLimits::default())
}

fn load_instances_limited(
    path: &Path,
    width: u32,
    height: u32,
    frame: usize,
    limits: &ImageLimits,
) -> Result<Vec<u32>> {
    if path.extension().is_some_and(|e| e.eq_ignore_ascii_case("png")) {
        let img = decode_image_bytes(&read_bytes(path)?, limits)
            .map_err(|message| DatasetError::Image { path: path.to_path_buf(), message })?;
        if (img.width(), img.height()) != (width, height) {
            return Err(DatasetError::BadFrame {
                frame,
                path: path.into(),
                message: format!(
                    "instance image is {}x{}, depth is {width}x{height}",
                    img.width(),
                    img.height()
                ),
            });
        }
        return match img {
            image::DynamicImage::ImageLuma16(g) => Ok(g.into_raw().into_iter().map(u32::from).collect()),
            image::DynamicImage::ImageLuma8(g) => Ok(g.into_raw().into_iter().map(u32::from).collect()),
            _ => Err(DatasetError::Image {
                path: path.into(),
                message: "instance PNG must be single-channel (8 or 16 bit)".into(),
            }),
        };
    }
    let a = read_npy(path)?;
    let (w, h) = a.expect_2d(path)?;
    if (w, h) != (width, height) {
        return Err(DatasetError::BadFrame {
            frame,
            path: path.into(),
            message: format!("instance image is {w}x{h}, depth is {width}x{height}"),
        });
    }
    match a.data {
        NpyData::U32(v) => Ok(v),
        NpyData::I32(v) => Ok(v.into_iter().map(|x| x.max(0) as u32).collect()),
        NpyData::U16(v) => Ok(v.into_iter().map(u32::from).collect()),
        NpyData::U8(v) => Ok(v.into_iter().map(u32::from).collect()),
        _ => Err(DatasetError::Image { path: path.into(), message: "instance ids must be integers".into() }),
    }
}

/// Snap an estimated up vector to a world axis when it is within this angle of it.
const UP_SNAP_ANGLE_DEG: f64 = 20.0;

/// Estimates the world's up direction from camera poses, for formats that do not define it.
///
/// Hand-held and robot cameras rarely roll, so each camera's x axis is nearly horizontal and its -y axis
/// leans towards up. The estimate is the mean of the cameras' -y axes with its component along the mean
/// x axis removed, snapped to the nearest world axis when within 20 degrees.
pub fn estimate_world_up(poses: &[Pose]) -> WorldUp {
    use zing3d_geometry::nalgebra::Vector3;
    let mut minus_y = Vector3::zeros();
    let mut x = Vector3::zeros();
    for p in poses {
        minus_y -= p.rotation * Vector3::y();
        x += p.rotation * Vector3::x();
    }
    if minus_y.norm() < 1e-9 {
        return WorldUp::minus_y_up();
    }
    let mut up = minus_y.normalize();
    if x.norm() > 1e-9 {
        let xn = x.normalize();
        let projected = up - xn * up.dot(&xn);
        if projected.norm() > 1e-6 {
            up = projected.normalize();
        }
    }
    for axis in [Vector3::x(), Vector3::y(), Vector3::z()] {
        for signed in [axis, -axis] {
            if up.dot(&signed) > UP_SNAP_ANGLE_DEG.to_radians().cos() {
                return WorldUp::from_up(signed).unwrap_or_default();
            }
        }
    }
    WorldUp::from_up(up).unwrap_or_default()
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Every 8-bit value, each alpha: the direct paths must give what `image`'s conversion gives.
    #[test]
    fn the_direct_rgb8_conversions_match_the_image_crate() {
        let (w, h) = (256u32, 7u32);
        let value = |x: u32, y: u32| ((x * 7 + y * 131) % 256) as u8;
        let alpha = |x: u32, y: u32| ((x * 13 + y * 29 + 5) % 256) as u8;
        let luma = image::GrayImage::from_fn(w, h, |x, y| image::Luma([value(x, y)]));
        let luma_alpha = image::GrayAlphaImage::from_fn(w, h, |x, y| image::LumaA([x as u8, alpha(x, y)]));
        let rgba = image::RgbaImage::from_fn(w, h, |x, y| {
            image::Rgba([x as u8, value(x, y), value(y, x), alpha(x, y)])
        });
        let rgb16 = image::ImageBuffer::<image::Rgb<u16>, _>::from_fn(w, h, |x, y| {
            image::Rgb([(x * 257) as u16, u16::from(value(x, y)) * 256, 65535])
        });
        for decoded in [
            image::DynamicImage::ImageLuma8(luma),
            image::DynamicImage::ImageLumaA8(luma_alpha),
            image::DynamicImage::ImageRgba8(rgba),
            image::DynamicImage::ImageRgb16(rgb16),
        ] {
            let expected = decoded.to_rgb8();
            let got = into_rgb8(decoded.clone());
            assert_eq!((got.width(), got.height()), (w, h), "{:?}", decoded.color());
            assert!(got == expected, "{:?}: the direct conversion differs from image's", decoded.color());
        }
    }
}
