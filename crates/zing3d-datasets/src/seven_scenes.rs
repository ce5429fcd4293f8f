//! 7-Scenes / 3DMatch / tsdf-fusion per-frame layout.
//!
//! ```text
//! <root>/camera-intrinsics.txt          3x3 K of the depth camera (optional: 7-Scenes' 585/585/320/240)
//! <root>/color-intrinsics.txt           optional 3x3 K of the colour camera, when it differs
//! <root>/gravity-direction.txt          optional: gravity in world coordinates (points down)
//! <root>[/<seq>]/frame-XXXXXX.color.{jpg,png}
//! <root>[/<seq>]/frame-XXXXXX.depth.png  uint16 millimetres, 0 and 65535 invalid
//! <root>[/<seq>]/frame-XXXXXX.pose.txt   4x4 world_from_camera, row-major
//! ```
//! Frames directly under the root and in its sub-folders (`frames/`, `seq-01/`, ...) are read in folder
//! then frame order. The root may also be a sequence folder whose parent holds the intrinsics.
//!
//! 7-Scenes' colour and depth images are not registered: its Kinect's colour camera has a focal length
//! of about 525 px against the depth camera's 585. When the depth intrinsics are 7-Scenes' own and no
//! `color-intrinsics.txt` says otherwise, the colour camera gets its nominal 525/525/320/240, so that
//! VLM boxes (drawn on colour) are mapped onto depth pixels and points take the right colour. What is
//! left is the cameras' 2.5 cm baseline: a few pixels at room depths.

use std::path::{Path, PathBuf};

use zing3d_geometry::nalgebra::Vector3;
use zing3d_geometry::{PinholeIntrinsics, WorldUp};

use crate::dataset::{
    ColorEncoding, DatasetFormat, DatasetIndex, DepthEncoding, FrameEntry, list_files, parse_floats,
    read_k_matrix, read_pose_file, read_text,
};
use crate::error::{DatasetError, Result, parse_err};

/// 7-Scenes' Kinect depth-camera intrinsics, used when no `camera-intrinsics.txt` exists.
const DEFAULT_K: (f64, f64, f64, f64) = (585.0, 585.0, 320.0, 240.0);
/// The nominal intrinsics of 7-Scenes' colour camera (not registered to depth).
const SEVEN_SCENES_COLOR_K: (f64, f64, f64, f64) = (525.0, 525.0, 320.0, 240.0);

fn is_color(name: &str) -> bool {
    name.starts_with("frame-") && (name.ends_with(".color.jpg") || name.ends_with(".color.png"))
}

fn frame_dirs(root: &Path) -> Vec<PathBuf> {
    let has_frames = |d: &Path| list_files(d, is_color).map(|f| !f.is_empty()).unwrap_or(false);
    let mut dirs = Vec::new();
    if has_frames(root) {
        dirs.push(root.to_path_buf());
    }
    if let Ok(rd) = crate::confine::read_dir(root) {
        let mut subs: Vec<PathBuf> =
            rd.filter_map(|e| e.ok().map(|e| e.path())).filter(|p| p.is_dir()).collect();
        subs.sort();
        dirs.extend(subs.into_iter().filter(|d| has_frames(d)));
    }
    dirs
}

pub(crate) fn detect(root: &Path) -> bool {
    !frame_dirs(root).is_empty()
}

fn find_up(root: &Path, name: &str) -> Option<PathBuf> {
    [Some(root.join(name)), root.parent().map(|p| p.join(name))].into_iter().flatten().find(|p| p.is_file())
}

pub(crate) fn index(root: &Path) -> Result<DatasetIndex> {
    let dirs = frame_dirs(root);
    let mut entries = Vec::new();
    for dir in &dirs {
        for color_path in list_files(dir, is_color)? {
            let name = color_path.file_name().and_then(|n| n.to_str()).unwrap_or_default();
            let stem = name.split('.').next().unwrap_or_default().to_string();
            let number: usize = stem
                .trim_start_matches("frame-")
                .parse()
                .map_err(|_| parse_err(&color_path, None, "frame number in the file name is not a number"))?;
            let depth_path = dir.join(format!("{stem}.depth.png"));
            let pose_path = dir.join(format!("{stem}.pose.txt"));
            let pose = read_pose_file(&pose_path);
            let display = if dirs.len() > 1 {
                format!("{}/{stem}", dir.file_name().and_then(|n| n.to_str()).unwrap_or_default())
            } else {
                stem.clone()
            };
            entries.push(FrameEntry {
                name: display,
                source_index: number,
                timestamp_s: None,
                color_path,
                depth_path,
                instance_path: None,
                pose,
            });
        }
    }
    let first = entries.first().ok_or_else(|| DatasetError::Empty {
        path: root.into(),
        reason: "no frame-*.color.* files".into(),
    })?;
    let (w, h) = crate::confine::image_dimensions(&first.depth_path)?;
    let mut warnings = Vec::new();
    let intrinsics = match find_up(root, "camera-intrinsics.txt") {
        Some(p) => PinholeIntrinsics::from_k_matrix(&read_k_matrix(&p)?, w, h)
            .map_err(|e| parse_err(&p, None, e.to_string()))?,
        None => {
            warnings.push(
                "no camera-intrinsics.txt: using the 7-Scenes Kinect default 585/585/320/240".to_string(),
            );
            let (fx, fy, cx, cy) = DEFAULT_K;
            PinholeIntrinsics::new(w, h, fx, fy, cx, cy).map_err(|e| parse_err(root, None, e.to_string()))?
        }
    };
    let color_intrinsics = match find_up(root, "color-intrinsics.txt") {
        Some(p) => Some(
            PinholeIntrinsics::from_k_matrix(&read_k_matrix(&p)?, w, h)
                .map_err(|e| parse_err(&p, None, e.to_string()))?,
        ),
        None if (intrinsics.fx, intrinsics.fy, intrinsics.cx, intrinsics.cy) == DEFAULT_K
            && (w, h) == (640, 480) =>
        {
            warnings.push(
                "7-Scenes depth intrinsics: colour is not registered to depth; using the colour camera's \
                 nominal 525/525/320/240 (override with color-intrinsics.txt)"
                    .to_string(),
            );
            let (fx, fy, cx, cy) = SEVEN_SCENES_COLOR_K;
            Some(
                PinholeIntrinsics::new(w, h, fx, fy, cx, cy)
                    .map_err(|e| parse_err(root, None, e.to_string()))?,
            )
        }
        None => None,
    };
    let world_up = match find_up(root, "gravity-direction.txt") {
        Some(p) => {
            let v: Vec<f64> = read_text(&p)?
                .lines()
                .enumerate()
                .map(|(i, l)| parse_floats(&p, i + 1, l))
                .collect::<Result<Vec<_>>>()?
                .concat();
            if v.len() != 3 {
                return Err(parse_err(&p, None, format!("expected 3 numbers, found {}", v.len())));
            }
            Some(
                WorldUp::from_gravity(Vector3::new(v[0], v[1], v[2]))
                    .map_err(|e| parse_err(&p, None, e.to_string()))?,
            )
        }
        None => None,
    };
    Ok(DatasetIndex {
        format: DatasetFormat::SevenScenes,
        root: root.to_path_buf(),
        entries,
        intrinsics,
        color_intrinsics,
        depth: DepthEncoding::Integer { units_per_metre: 1000.0, invalid: Some(u16::MAX) },
        color: ColorEncoding::ImageFile,
        world_up,
        skip_bad_poses: false,
        warnings,
        store: None,
    })
}
