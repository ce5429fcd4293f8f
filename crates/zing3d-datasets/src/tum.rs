//! TUM RGB-D benchmark layout.
//!
//! ```text
//! <root>/rgb.txt          "timestamp filename" per line, '#' comments
//! <root>/depth.txt        "timestamp filename"; depth PNGs are uint16, metres = value / 5000
//! <root>/groundtruth.txt  "timestamp tx ty tz qx qy qz qw": world_from_camera (OpenCV camera axes)
//! ```
//! Each depth image is paired with the colour image nearest in time, within 20 ms; its pose is interpolated
//! (linear / spherical) between the two ground-truth samples around the depth timestamp. Frames without a
//! colour partner or outside the ground truth are skipped with a warning. Intrinsics are TUM's published
//! calibrations, chosen from the folder name (`freiburg1`, `freiburg2`, `freiburg3`), else the ROS default.

use std::path::Path;

use zing3d_geometry::{PinholeIntrinsics, Pose, interpolate_pose, pose_from_translation_quaternion};

use crate::dataset::{
    ColorEncoding, DatasetFormat, DatasetIndex, DepthEncoding, FrameEntry, parse_floats, read_text,
};
use crate::error::{DatasetError, Result, parse_err};

/// Largest colour/depth timestamp difference for a pair, seconds.
pub const MAX_ASSOCIATION_GAP_S: f64 = 0.02;
/// Largest gap between ground-truth samples to interpolate across, seconds.
const MAX_POSE_GAP_S: f64 = 0.5;

pub(crate) fn detect(root: &Path) -> bool {
    ["rgb.txt", "depth.txt", "groundtruth.txt"].iter().all(|f| root.join(f).is_file())
}

fn read_list(path: &Path) -> Result<Vec<(f64, String)>> {
    let mut out = Vec::new();
    for (i, line) in read_text(path)?.lines().enumerate() {
        let t = line.trim();
        if t.is_empty() || t.starts_with('#') {
            continue;
        }
        let mut parts = t.split_whitespace();
        let (Some(ts), Some(file)) = (parts.next(), parts.next()) else {
            return Err(parse_err(path, Some(i + 1), "expected 'timestamp filename'"));
        };
        let ts: f64 = ts
            .parse()
            .ok()
            .filter(|t: &f64| t.is_finite())
            .ok_or_else(|| parse_err(path, Some(i + 1), format!("bad timestamp {ts:?}")))?;
        out.push((ts, file.to_string()));
    }
    out.sort_by(|a, b| a.0.total_cmp(&b.0));
    Ok(out)
}

fn read_groundtruth(path: &Path) -> Result<Vec<(f64, Pose)>> {
    groundtruth_from(path, &read_text(path)?)
}

/// Parses the text of a TUM `groundtruth.txt` (`timestamp tx ty tz qx qy qz qw` per line), sorted by time;
/// samples with non-finite values are left out. Errors name it `groundtruth.txt`.
pub fn parse_tum_groundtruth(text: &str) -> Result<Vec<(f64, Pose)>> {
    groundtruth_from(Path::new("groundtruth.txt"), text)
}

fn groundtruth_from(path: &Path, text: &str) -> Result<Vec<(f64, Pose)>> {
    let mut out = Vec::new();
    for (i, line) in text.lines().enumerate() {
        let t = line.trim();
        if t.is_empty() || t.starts_with('#') {
            continue;
        }
        let v = parse_floats(path, i + 1, t)?;
        if v.len() != 8 {
            return Err(parse_err(path, Some(i + 1), format!("expected 8 numbers, found {}", v.len())));
        }
        // Non-finite samples (tracking lost, or a timestamp out of range) are left out: frames there find
        // no pose and are skipped.
        if !v[0].is_finite() {
            continue;
        }
        if let Ok(p) = pose_from_translation_quaternion([v[1], v[2], v[3]], [v[4], v[5], v[6], v[7]]) {
            out.push((v[0], p));
        }
    }
    out.sort_by(|a, b| a.0.total_cmp(&b.0));
    Ok(out)
}

/// The pose at time `t`, interpolated between the ground-truth samples around it.
pub fn pose_at(groundtruth: &[(f64, Pose)], t: f64) -> std::result::Result<Pose, String> {
    let i = groundtruth.partition_point(|(ts, _)| *ts <= t);
    if i == 0 || i == groundtruth.len() {
        // Outside the samples: accept the nearest end if it is close enough.
        let end = if i == 0 { groundtruth.first() } else { groundtruth.last() };
        return match end {
            Some((ts, p)) if (ts - t).abs() <= MAX_ASSOCIATION_GAP_S => Ok(*p),
            _ => Err(format!("no ground-truth pose near t = {t:.4} s")),
        };
    }
    let (t0, p0) = groundtruth[i - 1];
    let (t1, p1) = groundtruth[i];
    if t1 - t0 > MAX_POSE_GAP_S {
        return Err(format!("ground truth has a {:.2} s gap around t = {t:.4} s", t1 - t0));
    }
    let s = if t1 > t0 { (t - t0) / (t1 - t0) } else { 0.0 };
    Ok(interpolate_pose(&p0, &p1, s))
}

fn intrinsics_for(root: &Path, w: u32, h: u32) -> Result<PinholeIntrinsics> {
    let name =
        root.canonicalize().unwrap_or_else(|_| root.to_path_buf()).to_string_lossy().to_ascii_lowercase();
    let (fx, fy, cx, cy) = if name.contains("freiburg1") || name.contains("fr1") {
        (517.3, 516.5, 318.6, 255.3)
    } else if name.contains("freiburg2") || name.contains("fr2") {
        (520.9, 521.0, 325.1, 249.7)
    } else if name.contains("freiburg3") || name.contains("fr3") {
        (535.4, 539.2, 320.1, 247.6)
    } else {
        (525.0, 525.0, 319.5, 239.5)
    };
    PinholeIntrinsics::new(w, h, fx, fy, cx, cy).map_err(|e| parse_err(root, None, e.to_string()))
}

pub(crate) fn index(root: &Path) -> Result<DatasetIndex> {
    let rgb = read_list(&root.join("rgb.txt"))?;
    let depth = read_list(&root.join("depth.txt"))?;
    let gt = read_groundtruth(&root.join("groundtruth.txt"))?;
    let mut warnings = Vec::new();
    let mut entries = Vec::new();
    for (i, (t_depth, depth_file)) in depth.iter().enumerate() {
        let j = rgb.partition_point(|(t, _)| t < t_depth);
        let nearest = [j.checked_sub(1), Some(j)]
            .into_iter()
            .flatten()
            .filter_map(|k| rgb.get(k))
            .min_by(|a, b| (a.0 - t_depth).abs().total_cmp(&(b.0 - t_depth).abs()));
        let Some((t_rgb, rgb_file)) = nearest.filter(|(t, _)| (t - t_depth).abs() <= MAX_ASSOCIATION_GAP_S)
        else {
            warnings.push(format!("depth {depth_file} has no colour image within 20 ms: skipped"));
            continue;
        };
        let name = Path::new(depth_file).file_stem().and_then(|s| s.to_str()).unwrap_or_default().to_string();
        entries.push(FrameEntry {
            name,
            source_index: i,
            timestamp_s: Some(*t_rgb),
            color_path: root.join(rgb_file),
            depth_path: root.join(depth_file),
            instance_path: None,
            pose: pose_at(&gt, *t_depth),
        });
    }
    let first = entries.first().ok_or_else(|| DatasetError::Empty {
        path: root.into(),
        reason: "no associated colour/depth pairs".into(),
    })?;
    let (w, h) = crate::confine::image_dimensions(&first.depth_path)?;
    Ok(DatasetIndex {
        format: DatasetFormat::Tum,
        root: root.to_path_buf(),
        entries,
        intrinsics: intrinsics_for(root, w, h)?,
        color_intrinsics: None,
        depth: DepthEncoding::Integer { units_per_metre: 5000.0, invalid: None },
        color: ColorEncoding::ImageFile,
        world_up: None,
        skip_bad_poses: true,
        warnings,
        store: None,
    })
}
