//! Replica as rendered by NICE-SLAM.
//!
//! ```text
//! <root>/cam_params.json              {"camera": {"w", "h", "fx", "fy", "cx", "cy", "scale"}}
//! <root>/<scene>/results/frameNNNNNN.jpg
//! <root>/<scene>/results/depthNNNNNN.png   uint16, metres = value / scale (6553.5)
//! <root>/<scene>/traj.txt             line N: frame N's world_from_camera, 16 numbers row-major
//! ```
//! The root may also be the scene folder itself (with `cam_params.json` there or one level up). The world
//! is +Z up.

use std::path::{Path, PathBuf};

use serde::Deserialize;
use zing3d_geometry::{PinholeIntrinsics, WorldUp, pose_from_row_major};

use crate::dataset::{
    ColorEncoding, DatasetFormat, DatasetIndex, DepthEncoding, FrameEntry, list_files, parse_floats,
    read_text,
};
use crate::error::{DatasetError, Result, parse_err};

#[derive(Deserialize)]
struct CamParams {
    camera: Camera,
}

#[derive(Deserialize)]
struct Camera {
    w: u32,
    h: u32,
    fx: f64,
    fy: f64,
    cx: f64,
    cy: f64,
    scale: f32,
}

fn scene_dir(root: &Path) -> Option<PathBuf> {
    if root.join("results").is_dir() && root.join("traj.txt").is_file() {
        return Some(root.to_path_buf());
    }
    let mut found: Vec<PathBuf> = crate::confine::read_dir(root)
        .ok()?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.join("results").is_dir() && p.join("traj.txt").is_file())
        .collect();
    found.sort();
    found.into_iter().next()
}

fn cam_params(root: &Path, scene: &Path) -> Option<PathBuf> {
    [root.join("cam_params.json"), scene.join("cam_params.json")]
        .into_iter()
        .chain(scene.parent().map(|p| p.join("cam_params.json")))
        .find(|p| p.is_file())
}

pub(crate) fn detect(root: &Path) -> bool {
    scene_dir(root).is_some_and(|s| cam_params(root, &s).is_some())
}

fn frame_number(name: &str, prefix: &str, ext: &[&str]) -> Option<usize> {
    let rest = name.strip_prefix(prefix)?;
    let (num, e) = rest.split_once('.')?;
    ext.contains(&e).then(|| num.parse().ok()).flatten()
}

pub(crate) fn index(root: &Path) -> Result<DatasetIndex> {
    let scene = scene_dir(root).ok_or_else(|| DatasetError::Missing {
        path: root.join("results"),
        what: "NICE-SLAM Replica results/ folder next to traj.txt".into(),
    })?;
    let params_path = cam_params(root, &scene).ok_or_else(|| DatasetError::Missing {
        path: root.join("cam_params.json"),
        what: "camera parameters".into(),
    })?;
    let params: CamParams = serde_json::from_str(&read_text(&params_path)?)
        .map_err(|e| parse_err(&params_path, Some(e.line()), e.to_string()))?;
    let c = params.camera;
    let intrinsics = PinholeIntrinsics::new(c.w, c.h, c.fx, c.fy, c.cx, c.cy)
        .map_err(|e| parse_err(&params_path, None, e.to_string()))?;
    let traj_path = scene.join("traj.txt");
    let traj = read_text(&traj_path)?;
    let traj_lines: Vec<&str> = traj.lines().collect();
    let results = scene.join("results");
    let mut entries = Vec::new();
    for color_path in list_files(&results, |n| frame_number(n, "frame", &["jpg", "png"]).is_some())? {
        let name = color_path.file_name().and_then(|n| n.to_str()).unwrap_or_default().to_string();
        let Some(n) = frame_number(&name, "frame", &["jpg", "png"]) else { continue };
        let stem = &name["frame".len()..name.find('.').unwrap_or(name.len())];
        let depth_path = results.join(format!("depth{stem}.png"));
        let pose = match traj_lines.get(n) {
            None => Err(format!("{} has no line {} for this frame", traj_path.display(), n + 1)),
            Some(line) => parse_floats(&traj_path, n + 1, line).map_err(|e| e.to_string()).and_then(|v| {
                pose_from_row_major(&v).map_err(|e| format!("{}:{}: {e}", traj_path.display(), n + 1))
            }),
        };
        entries.push(FrameEntry {
            name: stem.to_string(),
            source_index: n,
            timestamp_s: None,
            color_path,
            depth_path,
            instance_path: None,
            pose,
        });
    }
    entries.sort_by_key(|e| e.source_index);
    Ok(DatasetIndex {
        format: DatasetFormat::Replica,
        root: root.to_path_buf(),
        entries,
        intrinsics,
        color_intrinsics: None,
        depth: DepthEncoding::Integer { units_per_metre: c.scale, invalid: None },
        color: ColorEncoding::ImageFile,
        world_up: Some(WorldUp::z_up()),
        skip_bad_poses: false,
        warnings: Vec::new(),
        store: None,
    })
}
