//! habitat-sim sensor dumps.
//!
//! ```text
//! <root>/<prefix>-color_sensor.npy      uint8 H x W x 4 (RGBA)
//! <root>/<prefix>-depth_sensor.npy      float32 H x W, planar depth in metres, 0 = no hit
//! <root>/<prefix>-semantic_sensor.npy   optional uint32 H x W instance ids
//! <root>/<prefix>-state.json            {"pos": [x, y, z], "rot": [qx, qy, qz, qw]}: the *agent* in
//!                                       Habitat's world (+Y up); its camera follows OpenGL axes
//! ```
//! The colour/depth sensors sit [`SENSOR_HEIGHT_M`] above the agent with the agent's rotation, and the
//! camera is a pinhole with a 90 degree horizontal field of view (habitat-sim's default). Frames are
//! ordered by prefix. Each dump may come from a different scene: this reader does not assume a sequence.

use std::path::Path;

use serde::Deserialize;
use zing3d_geometry::{
    CameraConvention, PinholeIntrinsics, WorldUp, pose_from_translation_quaternion, world_from_camera_cv,
};

use crate::dataset::{
    ColorEncoding, DatasetFormat, DatasetIndex, DepthEncoding, FrameEntry, list_files, read_text,
};
use crate::error::{DatasetError, Result, parse_err};
use crate::npy::read_npy;

/// Height of habitat-sim's default sensors above the agent, metres.
pub const SENSOR_HEIGHT_M: f64 = 1.5;
/// habitat-sim's default horizontal field of view, degrees.
pub const DEFAULT_HFOV_DEG: f64 = 90.0;
const DEPTH_SUFFIX: &str = "-depth_sensor.npy";

#[derive(Deserialize)]
struct AgentState {
    pos: [f64; 3],
    rot: [f64; 4],
}

pub(crate) fn detect(root: &Path) -> bool {
    list_files(root, |n| n.ends_with(DEPTH_SUFFIX)).is_ok_and(|f| !f.is_empty())
}

fn sensor_pose(state_path: &Path) -> std::result::Result<zing3d_geometry::Pose, String> {
    let text = crate::dataset::read_text(state_path).map_err(|e| e.to_string())?;
    let s: AgentState = serde_json::from_str(&text).map_err(|e| format!("{}: {e}", state_path.display()))?;
    let pos = [s.pos[0], s.pos[1] + SENSOR_HEIGHT_M, s.pos[2]];
    let world_from_camera_gl = pose_from_translation_quaternion(pos, s.rot).map_err(|e| e.to_string())?;
    world_from_camera_cv(&world_from_camera_gl.to_homogeneous(), CameraConvention::OpenGl)
        .map_err(|e| e.to_string())
}

pub(crate) fn index(root: &Path) -> Result<DatasetIndex> {
    let depths = list_files(root, |n| n.ends_with(DEPTH_SUFFIX))?;
    let first = depths
        .first()
        .ok_or_else(|| DatasetError::Empty { path: root.into(), reason: "no *-depth_sensor.npy".into() })?;
    let (w, h) = read_npy(first)?.expect_2d(first)?;
    let intrinsics = PinholeIntrinsics::from_hfov(w, h, DEFAULT_HFOV_DEG.to_radians())
        .map_err(|e| parse_err(first, None, e.to_string()))?;
    let mut entries = Vec::new();
    for (i, depth_path) in depths.into_iter().enumerate() {
        let file = depth_path.file_name().and_then(|n| n.to_str()).unwrap_or_default();
        let prefix = file.trim_end_matches(DEPTH_SUFFIX).to_string();
        let color_path = root.join(format!("{prefix}-color_sensor.npy"));
        let semantic = root.join(format!("{prefix}-semantic_sensor.npy"));
        let state_path = root.join(format!("{prefix}-state.json"));
        if !state_path.is_file() {
            // Fail now with the file name rather than at load time.
            read_text(&state_path)?;
        }
        entries.push(FrameEntry {
            name: prefix,
            source_index: i,
            timestamp_s: None,
            color_path,
            depth_path,
            instance_path: semantic.is_file().then_some(semantic),
            pose: sensor_pose(&state_path),
        });
    }
    Ok(DatasetIndex {
        format: DatasetFormat::Habitat,
        root: root.to_path_buf(),
        entries,
        intrinsics,
        color_intrinsics: None,
        depth: DepthEncoding::Npy { units_per_metre: 1.0 },
        color: ColorEncoding::Npy,
        world_up: Some(WorldUp::y_up()),
        skip_bad_poses: false,
        warnings: Vec::new(),
        store: None,
    })
}
