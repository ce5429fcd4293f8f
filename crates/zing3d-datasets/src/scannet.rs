//! ScanNet export layout (as written by ScanNet's `SensReader`).
//!
//! ```text
//! <root>/color/N.jpg              colour, usually 1296x968
//! <root>/depth/N.png              uint16 millimetres, usually 640x480
//! <root>/pose/N.txt               4x4 world_from_camera; "-inf" rows where tracking was lost
//! <root>/intrinsic/intrinsic_depth.txt, intrinsic_color.txt   4x4 (upper-left 3x3 is K)
//! ```
//! Frames sort numerically (`2` before `10`). Frames with non-finite poses are skipped with a warning.
//! The world is +Z up.

use std::path::{Path, PathBuf};

use zing3d_geometry::{PinholeIntrinsics, WorldUp};

use crate::dataset::{
    ColorEncoding, DatasetFormat, DatasetIndex, DepthEncoding, FrameEntry, list_files, read_k_matrix,
    read_pose_file,
};
use crate::error::{DatasetError, Result, parse_err};

pub(crate) fn detect(root: &Path) -> bool {
    ["color", "depth", "pose", "intrinsic"].iter().all(|d| root.join(d).is_dir())
}

fn numeric_stem(p: &Path) -> Option<usize> {
    p.file_stem()?.to_str()?.parse().ok()
}

fn intrinsics_from(path: &Path, sample: &Path) -> Result<PinholeIntrinsics> {
    let (w, h) = crate::confine::image_dimensions(sample)?;
    PinholeIntrinsics::from_k_matrix(&read_k_matrix(path)?, w, h)
        .map_err(|e| parse_err(path, None, e.to_string()))
}

pub(crate) fn index(root: &Path) -> Result<DatasetIndex> {
    let mut depths: Vec<(usize, PathBuf)> = list_files(&root.join("depth"), |n| n.ends_with(".png"))?
        .into_iter()
        .filter_map(|p| numeric_stem(&p).map(|n| (n, p)))
        .collect();
    depths.sort_by_key(|(n, _)| *n);
    let first = depths
        .first()
        .ok_or_else(|| DatasetError::Empty { path: root.join("depth"), reason: "no depth images".into() })?;
    let color_of = |n: usize| -> PathBuf {
        let jpg = root.join("color").join(format!("{n}.jpg"));
        if jpg.is_file() { jpg } else { root.join("color").join(format!("{n}.png")) }
    };
    let intr = root.join("intrinsic");
    let intrinsics = intrinsics_from(&intr.join("intrinsic_depth.txt"), &first.1)?;
    let first_color = color_of(first.0);
    let color_k = intrinsics_from(&intr.join("intrinsic_color.txt"), &first_color)?;
    let color_intrinsics = ((color_k.width, color_k.height) != (intrinsics.width, intrinsics.height)
        || color_k != intrinsics)
        .then_some(color_k);
    let entries = depths
        .into_iter()
        .map(|(n, depth_path)| FrameEntry {
            name: n.to_string(),
            source_index: n,
            timestamp_s: None,
            color_path: color_of(n),
            depth_path,
            instance_path: None,
            pose: read_pose_file(&root.join("pose").join(format!("{n}.txt"))),
        })
        .collect();
    Ok(DatasetIndex {
        format: DatasetFormat::Scannet,
        root: root.to_path_buf(),
        entries,
        intrinsics,
        color_intrinsics,
        depth: DepthEncoding::Integer { units_per_metre: 1000.0, invalid: None },
        color: ColorEncoding::ImageFile,
        world_up: Some(WorldUp::z_up()),
        skip_bad_poses: true,
        warnings: Vec::new(),
        store: None,
    })
}
