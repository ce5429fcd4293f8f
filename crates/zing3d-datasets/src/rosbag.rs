//! ROS 2 bags: a rosbag2 MCAP file, or a rosbag2 folder (`metadata.yaml` beside its `.mcap` files).
//!
//! Indexing scans the bag once through `zing3d-ros` (topics chosen, colour matched to depth, poses
//! looked up in TF) and keeps the files open; a frame's images are read from its messages on demand
//! and decoded here with the same decoders as image files, so a bag and the folder it was recorded
//! from give the same frames.

use std::fs::File;
use std::io::{BufReader, Read};
use std::path::{Path, PathBuf};

use image::RgbImage;
use zing3d_geometry::DepthImage;
use zing3d_ros::{BagFrames, BagOptions, BagReader, ColorPixels, DepthPixels};

use crate::dataset::{
    ColorEncoding, DatasetFormat, DatasetIndex, DepthEncoding, FrameEntry, ImageLimits, decode_color,
    decode_image_bytes, list_files,
};
use crate::error::{DatasetError, Result, io_err};

/// Where a layout's frames come from when they are not image files of their own.
pub trait FrameStore: Send + Sync + std::fmt::Debug {
    /// The depth and the colour of an index entry (with why the colour looks damaged, if it does).
    ///
    /// # Errors
    /// A [`DatasetError`] naming the frame.
    fn load(
        &self,
        entry: &FrameEntry,
        limits: &ImageLimits,
    ) -> Result<(DepthImage, (RgbImage, Option<String>))>;

    /// What the source chose and dropped, for the run report.
    fn report(&self) -> serde_json::Value;
}

/// Whether `path` is a bag: a file that starts with the MCAP magic, or a rosbag2 folder
/// (`metadata.yaml`). A ROS 1 bag and a rosbag2 SQLite file are detected too, to be refused with the
/// conversion command rather than as an unknown layout.
pub(crate) fn detect(path: &Path) -> bool {
    if path.is_dir() {
        return path.join("metadata.yaml").is_file();
    }
    let mut head = [0u8; 16];
    crate::confine::checked(path).ok().and_then(|p| File::open(p).ok()).is_some_and(|mut f| {
        f.read_exact(&mut head).is_ok()
            && (zing3d_ros::is_mcap(&head) || head.starts_with(ROS1_MAGIC) || head.starts_with(SQLITE_MAGIC))
    })
}

/// The first bytes of a ROS 1 bag.
const ROS1_MAGIC: &[u8] = b"#ROSBAG";
/// The first bytes of an SQLite file (rosbag2's `.db3` storage).
const SQLITE_MAGIC: &[u8] = b"SQLite format 3\0";
/// What to do with a bag that is not rosbag2 MCAP.
const CONVERT: &str =
    "zing3d reads rosbag2 MCAP: convert with `ros2 bag convert` (rosbag2 SQLite) or `mcap convert` (ROS 1)";

/// The bag's files: the file itself, or a folder's `.mcap` files in the order rosbag2 splits them
/// (`name_0.mcap`, `name_1.mcap`, ..., `name_10.mcap`: by the number before the extension).
fn bag_files(path: &Path) -> Result<Vec<PathBuf>> {
    if !path.is_dir() {
        return Ok(vec![path.to_path_buf()]);
    }
    let mut files = list_files(path, |n| n.ends_with(".mcap"))?;
    let split = |p: &PathBuf| {
        let stem = p.file_stem().and_then(|s| s.to_str()).unwrap_or("");
        let digits = stem.len() - stem.trim_end_matches(|c: char| c.is_ascii_digit()).len();
        (stem[stem.len() - digits..].parse::<u64>().unwrap_or(0), p.clone())
    };
    files.sort_by_key(split);
    Ok(files)
}

/// The bag's files, or why a rosbag2 folder has none zing3d reads.
fn readable_files(path: &Path) -> Result<Vec<PathBuf>> {
    let files = bag_files(path)?;
    if files.is_empty() {
        let sqlite = list_files(path, |n| n.ends_with(".db3")).is_ok_and(|f| !f.is_empty());
        let what = if sqlite { "stores SQLite (.db3), not MCAP" } else { "has no .mcap file" };
        return Err(DatasetError::Bag {
            path: path.into(),
            message: format!("the rosbag2 folder {what}; {CONVERT}"),
        });
    }
    Ok(files)
}

fn open_files(files: &[PathBuf]) -> Result<Vec<BufReader<File>>> {
    files
        .iter()
        .map(|p| File::open(crate::confine::checked(p)?).map(BufReader::new).map_err(io_err(p)))
        .collect()
}

/// Indexes a bag with `options`.
pub(crate) fn index(path: &Path, options: &BagOptions) -> Result<DatasetIndex> {
    let files = readable_files(path)?;
    let bag_err = |e: zing3d_ros::RosError| DatasetError::Bag { path: path.into(), message: e.to_string() };
    let mut scanned = zing3d_ros::scan_bag(open_files(&files)?).map_err(bag_err)?;
    let frames = scanned.frames(options).map_err(bag_err)?;
    for w in &frames.warnings {
        tracing::warn!("{}: {w}", path.display());
    }
    let entries = frames
        .frames
        .iter()
        .enumerate()
        .map(|(i, f)| FrameEntry {
            name: format!("{i:06}"),
            source_index: i,
            timestamp_s: Some(f.stamp_ns as f64 / 1e9),
            color_path: files[f.color.file].clone(),
            depth_path: files[f.depth.file].clone(),
            instance_path: None,
            pose: Ok(f.world_from_camera),
        })
        .collect();
    let reader = BagReader::new(open_files(&files)?).map_err(bag_err)?;
    Ok(DatasetIndex {
        format: DatasetFormat::Rosbag,
        root: path.to_path_buf(),
        entries,
        intrinsics: frames.intrinsics,
        color_intrinsics: frames.color_intrinsics,
        depth: DepthEncoding::Integer { units_per_metre: 1000.0, invalid: None },
        color: ColorEncoding::ImageFile,
        world_up: None,
        skip_bad_poses: false,
        warnings: frames.warnings.clone(),
        store: Some(std::sync::Arc::new(BagStore { frames, reader })),
    })
}

/// A bag's frames, read from its messages.
#[derive(Debug)]
struct BagStore {
    frames: BagFrames,
    reader: BagReader<BufReader<File>>,
}

impl FrameStore for BagStore {
    fn load(
        &self,
        entry: &FrameEntry,
        limits: &ImageLimits,
    ) -> Result<(DepthImage, (RgbImage, Option<String>))> {
        let bad = |path: &Path, message: String| DatasetError::BadFrame {
            frame: entry.source_index,
            path: path.into(),
            message,
        };
        let frame = self
            .frames
            .frames
            .get(entry.source_index)
            .ok_or_else(|| bad(&entry.depth_path, "no such frame in the bag".into()))?;
        let depth = match self
            .reader
            .depth(&self.frames, frame, limits.max_dimension)
            .map_err(|e| bad(&entry.depth_path, e.to_string()))?
        {
            DepthPixels::Metres(d) => d,
            DepthPixels::Png { png, inverse } => {
                let luma = match decode_image_bytes(&png, limits).map_err(|m| bad(&entry.depth_path, m))? {
                    image::DynamicImage::ImageLuma16(l) => l,
                    other => {
                        return Err(bad(
                            &entry.depth_path,
                            format!("compressedDepth PNG is {:?}, not 16-bit grey", other.color()),
                        ));
                    }
                };
                let (w, h) = luma.dimensions();
                zing3d_ros::depth_from_png_values(w, h, luma.as_raw(), inverse)
                    .map_err(|m| bad(&entry.depth_path, m))?
            }
        };
        limits
            .check(depth.width() as usize, depth.height() as usize)
            .map_err(|m| bad(&entry.depth_path, m))?;
        let color = match self
            .reader
            .color(&self.frames, frame, limits.max_dimension)
            .map_err(|e| bad(&entry.color_path, e.to_string()))?
        {
            ColorPixels::Rgb(rgb) => {
                limits
                    .check(rgb.width() as usize, rgb.height() as usize)
                    .map_err(|m| bad(&entry.color_path, m))?;
                (rgb, None)
            }
            ColorPixels::Encoded(bytes) => decode_color(&bytes, ColorEncoding::ImageFile, limits)
                .map_err(|m| bad(&entry.color_path, m))?,
        };
        Ok((depth, color))
    }

    fn report(&self) -> serde_json::Value {
        serde_json::to_value(&self.frames.selection).unwrap_or_default()
    }
}

/// A bag at a glance: its topics, what would be chosen, and what the choice gives.
#[derive(Debug, Clone, serde::Serialize)]
pub struct BagInspection {
    /// `rosbag2-mcap`.
    pub format: &'static str,
    /// The bag.
    pub path: PathBuf,
    /// Its files.
    pub files: Vec<PathBuf>,
    /// Messages in all files.
    pub messages: u64,
    /// Whether a file ends before its footer.
    pub truncated: bool,
    /// Every topic.
    pub topics: Vec<zing3d_ros::TopicInfo>,
    /// What the options choose, when they can.
    pub selection: Option<zing3d_ros::Selection>,
    /// Why they cannot.
    pub selection_error: Option<String>,
    /// Frames with colour, depth and pose.
    pub frames: usize,
    /// The bag's time span, seconds.
    pub duration_s: f64,
    /// Warnings of the scan and the choice.
    pub warnings: Vec<String>,
}

/// Scans a bag and tries the choice `options` make, without failing on an ambiguous choice.
///
/// # Errors
/// When the bag cannot be read at all.
pub fn inspect_bag(path: &Path, options: &BagOptions) -> Result<BagInspection> {
    let files = readable_files(path)?;
    let bag_err = |e: zing3d_ros::RosError| DatasetError::Bag { path: path.into(), message: e.to_string() };
    let mut scanned = zing3d_ros::scan_bag(open_files(&files)?).map_err(bag_err)?;
    let topics = scanned.topics().to_vec();
    let (mut warnings, messages, truncated) = (scanned.warnings.clone(), scanned.messages, scanned.truncated);
    let (selection, selection_error, frames, duration_s) = match scanned.frames(options) {
        Ok(f) => {
            warnings = f.warnings.clone();
            let span = match (f.frames.first(), f.frames.last()) {
                (Some(a), Some(b)) => b.stamp_ns.saturating_sub(a.stamp_ns) as f64 / 1e9,
                _ => 0.0,
            };
            (Some(f.selection), None, f.frames.len(), span)
        }
        Err(e) => (None, Some(e.to_string()), 0, 0.0),
    };
    Ok(BagInspection {
        format: "rosbag2-mcap",
        path: path.into(),
        files,
        messages,
        truncated,
        topics,
        selection,
        selection_error,
        frames,
        duration_s,
        warnings,
    })
}
