//! zing3d's generic manifest, for a robot's own logs. Documented in `docs/datasets.md`.
//!
//! A TOML or JSON file (`zing3d.toml`, `zing3d.json`, `manifest.toml`, `manifest.json` in the folder, or
//! the file itself) with `format = "zing3d-manifest"`, `version = 1`, a `camera` table and `frames`:
//!
//! ```toml
//! format = "zing3d-manifest"
//! version = 1
//! [camera]
//! width = 640
//! height = 480
//! fx = 525.0          # or: hfov_deg = 90.0
//! fy = 525.0
//! cx = 319.5
//! cy = 239.5
//! depth_scale = 1000.0        # raw integer depth units per metre (PNG); float .npy depth is metres
//! depth_invalid = 65535       # optional extra "no depth" value
//! pose_convention = "opencv"  # or "opengl" / "paper" (camera axes of the poses below)
//! up = [0.0, 0.0, 1.0]        # optional world up; estimated from the poses otherwise
//! [[frames]]
//! color = "rgb/000000.png"    # relative to the manifest
//! depth = "depth/000000.png"  # 16-bit PNG or .npy
//! instances = "instance/000000.png"  # optional: 16-bit PNG or integer .npy instance ids, 0 = none
//! timestamp = 0.0             # optional, seconds
//! world_from_camera = [1,0,0,0, 0,1,0,0, 0,0,1,0, 0,0,0,1]   # 16 numbers, row-major
//! # or: position = [x, y, z] and orientation_xyzw = [qx, qy, qz, qw]
//! ```

use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};
use zing3d_geometry::nalgebra::{Matrix4, Vector3};
use zing3d_geometry::{
    CameraConvention, PinholeIntrinsics, WorldUp, pose_from_translation_quaternion, world_from_camera_cv,
};

use crate::dataset::{ColorEncoding, DatasetFormat, DatasetIndex, DepthEncoding, FrameEntry, read_text};
use crate::error::{DatasetError, Result, parse_err};

/// The `format` value a manifest must carry.
pub const MANIFEST_FORMAT: &str = "zing3d-manifest";
/// The manifest version this reader understands.
pub const MANIFEST_VERSION: u32 = 1;
const FILE_NAMES: [&str; 4] = ["zing3d.toml", "zing3d.json", "manifest.toml", "manifest.json"];

/// A manifest file's contents.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Manifest {
    /// Must be `"zing3d-manifest"`.
    pub format: String,
    /// Must be 1.
    pub version: u32,
    /// The camera shared by all frames.
    pub camera: ManifestCamera,
    /// The frames, in order.
    pub frames: Vec<ManifestFrame>,
}

/// The camera of a manifest.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ManifestCamera {
    /// Depth image width, pixels.
    pub width: u32,
    /// Depth image height, pixels.
    pub height: u32,
    /// Focal length x, pixels.
    pub fx: Option<f64>,
    /// Focal length y, pixels.
    pub fy: Option<f64>,
    /// Principal point x, pixels (default: the image centre, `(width - 1) / 2`).
    pub cx: Option<f64>,
    /// Principal point y, pixels (default: the image centre, `(height - 1) / 2`).
    pub cy: Option<f64>,
    /// Horizontal field of view, degrees (instead of fx/fy).
    pub hfov_deg: Option<f64>,
    /// Raw integer depth units per metre (default 1000).
    #[serde(default = "default_depth_scale")]
    pub depth_scale: f32,
    /// An extra raw value meaning "no depth".
    pub depth_invalid: Option<u16>,
    /// Camera axes of the poses (default OpenCV).
    #[serde(default)]
    pub pose_convention: CameraConvention,
    /// World up vector; estimated from the poses when absent.
    pub up: Option<[f64; 3]>,
}

fn default_depth_scale() -> f32 {
    1000.0
}

/// One frame of a manifest.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ManifestFrame {
    /// Colour image, relative to the manifest.
    pub color: PathBuf,
    /// Depth image (16-bit PNG or `.npy`), relative to the manifest.
    pub depth: PathBuf,
    /// Per-pixel instance ids (16-bit PNG or integer `.npy`, 0 = no object), relative to the manifest.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub instances: Option<PathBuf>,
    /// Seconds.
    pub timestamp: Option<f64>,
    /// 16 numbers, row-major `world_from_camera`.
    pub world_from_camera: Option<Vec<f64>>,
    /// Camera position in the world, metres (with `orientation_xyzw`).
    pub position: Option<[f64; 3]>,
    /// Camera orientation as a quaternion `[qx, qy, qz, qw]`.
    pub orientation_xyzw: Option<[f64; 4]>,
}

fn manifest_path(root: &Path) -> Option<PathBuf> {
    if root.is_file() {
        return Some(root.to_path_buf());
    }
    FILE_NAMES.iter().map(|n| root.join(n)).find(|p| p.is_file())
}

pub(crate) fn detect(root: &Path) -> bool {
    manifest_path(root)
        .is_some_and(|p| crate::dataset::read_text(&p).is_ok_and(|t| t.contains(MANIFEST_FORMAT)))
}

/// Parses a manifest file (TOML, or JSON when the name ends in `.json`).
pub fn read_manifest(path: &Path) -> Result<Manifest> {
    let json = path.extension().is_some_and(|e| e.eq_ignore_ascii_case("json"));
    manifest_from(path, &read_text(path)?, json)
}

/// Parses a manifest's text: JSON when it starts with `{`, TOML otherwise (errors name it `zing3d.toml`).
pub fn parse_manifest(text: &str) -> Result<Manifest> {
    let json = text.trim_start().starts_with('{');
    manifest_from(Path::new(if json { "zing3d.json" } else { "zing3d.toml" }), text, json)
}

fn manifest_from(path: &Path, text: &str, json: bool) -> Result<Manifest> {
    let m: Manifest = if json {
        serde_json::from_str(text).map_err(|e| parse_err(path, Some(e.line()), e.to_string()))?
    } else {
        toml::from_str(text).map_err(|e| parse_err(path, None, e.to_string()))?
    };
    if m.format != MANIFEST_FORMAT {
        return Err(parse_err(path, None, format!("format is {:?}, expected {MANIFEST_FORMAT:?}", m.format)));
    }
    if m.version != MANIFEST_VERSION {
        return Err(parse_err(
            path,
            None,
            format!("version {} is not supported (this reader reads {MANIFEST_VERSION})", m.version),
        ));
    }
    Ok(m)
}

fn frame_pose(
    f: &ManifestFrame,
    convention: CameraConvention,
) -> std::result::Result<zing3d_geometry::Pose, String> {
    let m = match (&f.world_from_camera, f.position, f.orientation_xyzw) {
        (Some(v), None, None) => {
            if v.len() != 16 {
                return Err(format!("world_from_camera has {} numbers, expected 16", v.len()));
            }
            Matrix4::from_row_slice(v)
        }
        (None, Some(p), Some(q)) => {
            pose_from_translation_quaternion(p, q).map_err(|e| e.to_string())?.to_homogeneous()
        }
        _ => return Err("give either world_from_camera or position + orientation_xyzw".into()),
    };
    world_from_camera_cv(&m, convention).map_err(|e| e.to_string())
}

pub(crate) fn index(root: &Path) -> Result<DatasetIndex> {
    let path = manifest_path(root).ok_or_else(|| DatasetError::Missing {
        path: root.join(FILE_NAMES[0]),
        what: "zing3d manifest".into(),
    })?;
    let m = read_manifest(&path)?;
    let base = path.parent().unwrap_or(Path::new(".")).to_path_buf();
    let c = &m.camera;
    // A principal point not given is the image centre.
    let intrinsics =
        PinholeIntrinsics::from_description(c.width, c.height, c.fx, c.fy, (c.cx, c.cy), c.hfov_deg)
            .map_err(|e| parse_err(&path, None, format!("camera: {e}")))?;
    let world_up = match c.up {
        Some(u) => {
            Some(WorldUp::from_up(Vector3::from(u)).map_err(|e| parse_err(&path, None, e.to_string()))?)
        }
        None => None,
    };
    let npy_depth = m.frames.first().is_some_and(|f| f.depth.extension().is_some_and(|e| e == "npy"));
    let entries = m
        .frames
        .iter()
        .enumerate()
        .map(|(i, f)| FrameEntry {
            name: f.depth.file_stem().and_then(|s| s.to_str()).unwrap_or_default().to_string(),
            source_index: i,
            timestamp_s: f.timestamp,
            color_path: base.join(&f.color),
            depth_path: base.join(&f.depth),
            instance_path: f.instances.as_ref().map(|p| base.join(p)),
            pose: frame_pose(f, c.pose_convention).map_err(|e| format!("{} frame {i}: {e}", path.display())),
        })
        .collect();
    Ok(DatasetIndex {
        format: DatasetFormat::Manifest,
        root: path.clone(),
        entries,
        intrinsics,
        color_intrinsics: None,
        depth: if npy_depth {
            DepthEncoding::Npy { units_per_metre: c.depth_scale }
        } else {
            DepthEncoding::Integer { units_per_metre: c.depth_scale, invalid: c.depth_invalid }
        },
        color: ColorEncoding::ImageFile,
        world_up,
        skip_bad_poses: false,
        warnings: Vec::new(),
        store: None,
    })
}
