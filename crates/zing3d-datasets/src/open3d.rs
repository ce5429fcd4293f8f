//! Open3D / Redwood / ICL-NUIM layout.
//!
//! ```text
//! <root>/image/NNNNN.{jpg,png}  or  <root>/color/NNNNN.{jpg,png}
//! <root>/depth/NNNNN.png               uint16 millimetres, 0 invalid
//! <root>/trajectory.log  or  <root>/<any sub-folder>/trajectory.log
//!     Open3D log: for each frame a line "i j n" (i = frame number) then 4 rows of world_from_camera
//! <root>/camera*.json or intrinsic*.json  optional Open3D PinholeCameraIntrinsic
//!     {"width", "height", "intrinsic_matrix": [9 numbers, column-major]}
//! ```
//! Without a camera file the PrimeSense default (525, 525, 319.5, 239.5) is used, as Open3D does.
//! Colour and depth files pair by sorted order. The world's up axis is estimated from the poses.

use std::collections::HashMap;
use std::path::{Path, PathBuf};

use serde::Deserialize;
use zing3d_geometry::nalgebra::Matrix3;
use zing3d_geometry::{PinholeIntrinsics, Pose, pose_from_row_major};

use crate::dataset::{
    ColorEncoding, DatasetFormat, DatasetIndex, DepthEncoding, FrameEntry, list_files, parse_floats,
    read_text,
};
use crate::error::{DatasetError, Result, parse_err};

/// Open3D's `PinholeCameraIntrinsicParameters.PrimeSenseDefault`.
const PRIMESENSE: (f64, f64, f64, f64) = (525.0, 525.0, 319.5, 239.5);

fn is_image(n: &str) -> bool {
    let l = n.to_ascii_lowercase();
    l.ends_with(".jpg") || l.ends_with(".jpeg") || l.ends_with(".png")
}

fn color_dir(root: &Path) -> Option<PathBuf> {
    ["image", "color", "rgb"].iter().map(|d| root.join(d)).find(|p| p.is_dir())
}

fn trajectory(root: &Path) -> Option<PathBuf> {
    let direct = root.join("trajectory.log");
    if direct.is_file() {
        return Some(direct);
    }
    let mut subs: Vec<PathBuf> = crate::confine::read_dir(root)
        .ok()?
        .filter_map(|e| e.ok().map(|e| e.path().join("trajectory.log")))
        .filter(|p| p.is_file())
        .collect();
    subs.sort();
    subs.into_iter().next()
}

pub(crate) fn detect(root: &Path) -> bool {
    root.join("depth").is_dir() && color_dir(root).is_some() && trajectory(root).is_some()
}

/// Parses an Open3D trajectory log into frame number -> pose (or the reason it is unusable).
pub fn parse_trajectory_log(path: &Path) -> Result<Vec<(usize, std::result::Result<Pose, String>)>> {
    parse_trajectory(path, &read_text(path)?)
}

/// Parses the text of an Open3D trajectory log (errors name it `trajectory.log`).
pub fn parse_trajectory_log_text(text: &str) -> Result<Vec<(usize, std::result::Result<Pose, String>)>> {
    parse_trajectory(Path::new("trajectory.log"), text)
}

fn parse_trajectory(path: &Path, text: &str) -> Result<Vec<(usize, std::result::Result<Pose, String>)>> {
    let lines: Vec<(usize, &str)> =
        text.lines().enumerate().map(|(i, l)| (i + 1, l)).filter(|(_, l)| !l.trim().is_empty()).collect();
    if !lines.len().is_multiple_of(5) {
        return Err(parse_err(
            path,
            None,
            format!("{} non-empty lines is not a multiple of 5 (header + 4 rows per frame)", lines.len()),
        ));
    }
    let mut out = Vec::with_capacity(lines.len() / 5);
    for block in lines.chunks(5) {
        let (hdr_no, hdr) = block[0];
        let ids = parse_floats(path, hdr_no, hdr)?;
        if ids.len() != 3 || !(0.0..=u32::MAX as f64).contains(&ids[0]) || ids[0].fract() != 0.0 {
            return Err(parse_err(path, Some(hdr_no), "expected a header line of three integers"));
        }
        let mut values = Vec::with_capacity(16);
        for &(no, row) in &block[1..] {
            let v = parse_floats(path, no, row)?;
            if v.len() != 4 {
                return Err(parse_err(path, Some(no), "expected 4 numbers in a matrix row"));
            }
            values.extend(v);
        }
        out.push((
            ids[0] as usize,
            pose_from_row_major(&values).map_err(|e| format!("{}:{}: {e}", path.display(), hdr_no)),
        ));
    }
    Ok(out)
}

/// A frame of the layout: colour and depth, or the one of them that is there.
enum Pair {
    Both(PathBuf, PathBuf),
    ColorOnly(PathBuf),
    DepthOnly(PathBuf),
}

/// The frame number in a file name: its last run of digits.
fn frame_number(path: &Path) -> Option<u64> {
    let stem = path.file_stem()?.to_str()?;
    let end = stem.rfind(|c: char| c.is_ascii_digit())? + 1;
    let start = stem[..end].rfind(|c: char| !c.is_ascii_digit()).map_or(0, |i| i + 1);
    stem[start..end].parse().ok()
}

/// Pairs colour and depth images: by sorted order when there are as many of each, otherwise by the frame
/// number in their names, so that a missing file loses only its own frame (which is then unusable: skipped
/// when reading leniently). Without frame numbers, unequal counts are an error.
fn pair_frames(
    colors: Vec<PathBuf>,
    depths: Vec<PathBuf>,
    depth_dir: &Path,
    color_dir: &Path,
) -> Result<Vec<Pair>> {
    if colors.len() == depths.len() {
        return Ok(colors.into_iter().zip(depths).map(|(c, d)| Pair::Both(c, d)).collect());
    }
    let numbered = |files: Vec<PathBuf>| -> Option<std::collections::BTreeMap<u64, PathBuf>> {
        let n = files.len();
        let map: std::collections::BTreeMap<u64, PathBuf> =
            files.into_iter().map(|p| frame_number(&p).map(|k| (k, p))).collect::<Option<_>>()?;
        (map.len() == n).then_some(map)
    };
    let (nc, nd) = (colors.len(), depths.len());
    let (Some(mut by_color), Some(mut by_depth)) = (numbered(colors), numbered(depths)) else {
        return Err(parse_err(
            depth_dir,
            None,
            format!(
                "{nd} depth images but {nc} colour images in {}, and their names carry no frame numbers to pair them by",
                color_dir.display()
            ),
        ));
    };
    let keys: std::collections::BTreeSet<u64> = by_color.keys().chain(by_depth.keys()).copied().collect();
    Ok(keys
        .into_iter()
        .filter_map(|k| match (by_color.remove(&k), by_depth.remove(&k)) {
            (Some(c), Some(d)) => Some(Pair::Both(c, d)),
            (Some(c), None) => Some(Pair::ColorOnly(c)),
            (None, Some(d)) => Some(Pair::DepthOnly(d)),
            (None, None) => None,
        })
        .collect())
}

#[derive(Deserialize)]
struct CameraJson {
    width: u32,
    height: u32,
    intrinsic_matrix: Vec<f64>,
}

fn camera_file(root: &Path) -> Option<PathBuf> {
    let mut c: Vec<PathBuf> = crate::confine::read_dir(root)
        .ok()?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| {
            let n = p.file_name().and_then(|n| n.to_str()).unwrap_or_default().to_ascii_lowercase();
            n.ends_with(".json") && (n.starts_with("camera") || n.starts_with("intrinsic"))
        })
        .collect();
    c.sort();
    c.into_iter().next()
}

pub(crate) fn index(root: &Path) -> Result<DatasetIndex> {
    let color_dir = color_dir(root).ok_or_else(|| DatasetError::Missing {
        path: root.join("image"),
        what: "colour images (image/ or color/)".into(),
    })?;
    let depth_dir = root.join("depth");
    let traj_path = trajectory(root).ok_or_else(|| DatasetError::Missing {
        path: root.join("trajectory.log"),
        what: "Open3D trajectory".into(),
    })?;
    let colors = list_files(&color_dir, is_image)?;
    let depths = list_files(&depth_dir, |n| n.to_ascii_lowercase().ends_with(".png"))?;
    let first_depth = depths.first().cloned();
    let pairs = pair_frames(colors, depths, &depth_dir, &color_dir)?;
    let poses: HashMap<usize, std::result::Result<Pose, String>> =
        parse_trajectory_log(&traj_path)?.into_iter().collect();
    let mut warnings = Vec::new();
    let intrinsics = match camera_file(root) {
        Some(p) => {
            let cam: CameraJson = serde_json::from_str(&read_text(&p)?)
                .map_err(|e| parse_err(&p, Some(e.line()), e.to_string()))?;
            if cam.intrinsic_matrix.len() != 9 {
                return Err(parse_err(&p, None, "intrinsic_matrix must have 9 numbers"));
            }
            let k = Matrix3::from_column_slice(&cam.intrinsic_matrix);
            PinholeIntrinsics::from_k_matrix(&k, cam.width, cam.height)
                .map_err(|e| parse_err(&p, None, e.to_string()))?
        }
        None => {
            let first = first_depth.ok_or_else(|| DatasetError::Empty {
                path: depth_dir.clone(),
                reason: "no depth images".into(),
            })?;
            let (w, h) = crate::confine::image_dimensions(&first)?;
            warnings.push(
                "no camera JSON: using Open3D's PrimeSense default intrinsics 525/525/319.5/239.5"
                    .to_string(),
            );
            let (fx, fy, cx, cy) = PRIMESENSE;
            PinholeIntrinsics::new(w, h, fx, fy, cx, cy).map_err(|e| parse_err(root, None, e.to_string()))?
        }
    };
    let entries = pairs
        .into_iter()
        .enumerate()
        .map(|(i, pair)| {
            let (color_path, depth_path, missing) = match pair {
                Pair::Both(c, d) => (c, d, None),
                Pair::ColorOnly(c) => {
                    let d = depth_dir.join(c.file_name().unwrap_or_default()).with_extension("png");
                    let why = format!("no depth image for colour image {}", c.display());
                    (c, d, Some(why))
                }
                Pair::DepthOnly(d) => {
                    let c = color_dir.join(d.file_name().unwrap_or_default());
                    let why = format!("no colour image for depth image {}", d.display());
                    (c, d, Some(why))
                }
            };
            let name = depth_path.file_stem().and_then(|s| s.to_str()).unwrap_or_default().to_string();
            let pose = match missing {
                // An unusable frame: skipped when lenient, an error naming the missing file otherwise.
                Some(why) => Err(why),
                None => poses
                    .get(&i)
                    .cloned()
                    .unwrap_or_else(|| Err(format!("{} has no pose for frame {i}", traj_path.display()))),
            };
            FrameEntry {
                name,
                source_index: i,
                timestamp_s: None,
                color_path,
                depth_path,
                instance_path: None,
                pose,
            }
        })
        .collect();
    Ok(DatasetIndex {
        format: DatasetFormat::Open3d,
        root: root.to_path_buf(),
        entries,
        intrinsics,
        color_intrinsics: None,
        depth: DepthEncoding::Integer { units_per_metre: 1000.0, invalid: None },
        color: ColorEncoding::ImageFile,
        world_up: None,
        skip_bad_poses: false,
        warnings,
        store: None,
    })
}
