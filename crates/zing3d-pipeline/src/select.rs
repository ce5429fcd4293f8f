//! Which of a chunk's frames the VLM is sent: the fewest that see the chunk's surface.
//!
//! Each frame's depth, sampled every [`FrameSelectConfig::stride_px`] pixels and lifted to the world
//! by its pose, marks the voxels ([`FrameSelectConfig::voxel_m`]) it sees. Frames are then picked
//! greedily, each time the one that sees most voxels no picked frame sees, until the budget is spent
//! or the next frame would add less than [`FrameSelectConfig::min_gain`] of the chunk's surface
//! (the union of all frames' voxels). The picked frames go in time order. Frames not sent still
//! serve the engine: their depth is fused and segmented with the chunk's, and the boxes of the sent
//! frames vote on those segments.
//!
//! A chunk without usable depth (no frame sees anything) falls back to frames evenly spaced in time.

use std::sync::Arc;

use rustc_hash::FxHashSet;
use serde::{Deserialize, Serialize};
use zing3d_datasets::Frame;
use zing3d_vlm::{ChunkFrame, ChunkRequest, VlmRunner};

use crate::BuildOptions;

/// Frames of a chunk sent to a live VLM (or the simulator) by default, chosen by coverage: the
/// token curve's choice (docs/vlm.md, "Tokens and cost"; `cargo bench -p zing3d-synth --bench tokens`).
pub const DEFAULT_FRAMES_PER_CALL: FramesPerCall = FramesPerCall::All;

/// The frames-per-call a run uses: the options', else the default for its backend (every frame for
/// a replay, whose answers were recorded for whole chunks).
pub(crate) fn frames_per_call_of(options: &BuildOptions, runner: &VlmRunner) -> FramesPerCall {
    options.frames_per_call.unwrap_or(if runner.backend().replays_recordings() {
        FramesPerCall::All
    } else {
        DEFAULT_FRAMES_PER_CALL
    })
}

/// The VLM request of chunk `chunk_index` carrying only the frames at positions `sent`.
pub(crate) fn chunk_request_of(chunk_index: usize, frames: &[Frame], sent: &[usize]) -> ChunkRequest {
    ChunkRequest {
        chunk_index,
        frames: sent
            .iter()
            .filter_map(|&i| frames.get(i))
            .map(|f| ChunkFrame { name: f.name.clone(), image: Arc::new(f.color.clone()) })
            .collect(),
    }
}

/// How many frames of a chunk are sent to the VLM.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum FramesPerCall {
    /// Every frame of the chunk (as the paper does).
    All,
    /// At most this many, chosen by coverage.
    Budget(usize),
}

impl FramesPerCall {
    /// Parses `all` or a positive count.
    ///
    /// # Errors
    /// A message for anything else.
    pub fn parse(s: &str) -> Result<Self, String> {
        match s.trim() {
            "all" => Ok(Self::All),
            n => match n.parse::<usize>() {
                Ok(k) if k > 0 => Ok(Self::Budget(k)),
                _ => Err(format!("frames per call must be `all` or a positive count, not `{s}`")),
            },
        }
    }

    /// `all` or the count.
    #[must_use]
    pub fn key(&self) -> String {
        match self {
            Self::All => "all".into(),
            Self::Budget(k) => k.to_string(),
        }
    }
}

/// Settings of the coverage selection.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct FrameSelectConfig {
    /// Voxel side of the coverage grid, metres.
    pub voxel_m: f64,
    /// Depth is sampled every this many pixels in each direction.
    pub stride_px: u32,
    /// Depth beyond this is not counted (far readings are noisy and rarely grounded), metres.
    pub max_depth_m: f64,
    /// A frame that would add less than this share of the chunk's surface is not sent, even within
    /// the budget (0 sends the whole budget).
    pub min_gain: f64,
}

impl Default for FrameSelectConfig {
    fn default() -> Self {
        Self { voxel_m: 0.1, stride_px: 8, max_depth_m: 3.5, min_gain: 0.03 }
    }
}

/// The voxels a frame sees.
fn seen_voxels(frame: &Frame, cfg: &FrameSelectConfig) -> FxHashSet<(i32, i32, i32)> {
    let mut out = FxHashSet::default();
    let depth = &frame.depth;
    let stride = cfg.stride_px.max(1);
    let inv = 1.0 / cfg.voxel_m.max(1e-3);
    for v in (stride / 2..depth.height()).step_by(stride as usize) {
        for u in (stride / 2..depth.width()).step_by(stride as usize) {
            let Some(d) = depth.get(u, v) else { continue };
            let d = f64::from(d);
            if !(d > 0.0 && d <= cfg.max_depth_m) {
                continue;
            }
            let p_camera = frame.intrinsics.unproject(f64::from(u) + 0.5, f64::from(v) + 0.5, d);
            let p_world = frame.world_from_camera * p_camera;
            if !(p_world.x.is_finite() && p_world.y.is_finite() && p_world.z.is_finite()) {
                continue;
            }
            #[allow(clippy::cast_possible_truncation)]
            let key = (
                (p_world.x * inv).floor() as i32,
                (p_world.y * inv).floor() as i32,
                (p_world.z * inv).floor() as i32,
            );
            out.insert(key);
        }
    }
    out
}

/// The positions (into `frames`, ascending) of the frames to send under `budget`.
#[must_use]
pub fn select_frames(frames: &[Frame], budget: FramesPerCall, cfg: &FrameSelectConfig) -> Vec<usize> {
    let n = frames.len();
    let k = match budget {
        FramesPerCall::All => return (0..n).collect(),
        FramesPerCall::Budget(k) if k >= n => return (0..n).collect(),
        FramesPerCall::Budget(k) => k.max(1),
    };
    let seen: Vec<FxHashSet<(i32, i32, i32)>> = frames.iter().map(|f| seen_voxels(f, cfg)).collect();
    let union: FxHashSet<(i32, i32, i32)> = seen.iter().flatten().copied().collect();
    if union.is_empty() {
        return evenly_spaced(n, k);
    }
    #[allow(clippy::cast_precision_loss)]
    let min_gain = (cfg.min_gain.max(0.0) * union.len() as f64).ceil() as usize;
    let mut covered: FxHashSet<(i32, i32, i32)> = FxHashSet::default();
    let mut picked: Vec<usize> = Vec::with_capacity(k);
    while picked.len() < k {
        // The frame adding most; ties go to the earlier frame.
        let best = (0..n)
            .filter(|i| !picked.contains(i))
            .map(|i| (seen[i].iter().filter(|v| !covered.contains(*v)).count(), i))
            .max_by(|a, b| a.0.cmp(&b.0).then(b.1.cmp(&a.1)));
        let Some((gain, i)) = best else { break };
        if !picked.is_empty() && (gain == 0 || gain < min_gain) {
            break;
        }
        covered.extend(seen[i].iter().copied());
        picked.push(i);
    }
    picked.sort_unstable();
    picked
}

/// `k` of `n` positions evenly spaced, first and last included.
fn evenly_spaced(n: usize, k: usize) -> Vec<usize> {
    if k >= n {
        return (0..n).collect();
    }
    if k == 1 {
        return vec![n / 2];
    }
    let mut out: Vec<usize> = (0..k).map(|j| (j * (n - 1) + (k - 1) / 2) / (k - 1)).collect();
    out.dedup();
    out
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;
    use zing3d_geometry::nalgebra::{Translation3, UnitQuaternion, Vector3};
    use zing3d_geometry::{DepthImage, PinholeIntrinsics, Pose};

    /// A frame looking along +z from `x` at a wall 2 m away.
    fn frame(index: usize, x: f64, depth_m: f32) -> Frame {
        let (w, h) = (64u32, 48u32);
        let intrinsics = PinholeIntrinsics::new(w, h, 50.0, 50.0, 32.0, 24.0).unwrap();
        let depth = DepthImage::from_metres(w, h, vec![depth_m; (w * h) as usize]).unwrap();
        let world_from_camera = Pose::from_parts(
            Translation3::new(x, 0.0, 0.0),
            UnitQuaternion::from_axis_angle(&Vector3::y_axis(), 0.0),
        );
        Frame {
            index,
            name: format!("{index:05}"),
            source_index: index,
            timestamp_s: None,
            color: image::RgbImage::new(w, h),
            depth,
            intrinsics,
            color_intrinsics: None,
            world_from_camera,
            instances: None,
            color_path: "c.png".into(),
            depth_path: "d.png".into(),
        }
    }

    #[test]
    fn a_frame_that_sees_what_others_see_is_left_out() {
        // Frames 0-2 look at the same stretch of wall; 3 and 4 at new stretches.
        let frames: Vec<Frame> =
            [0.0, 0.02, 0.04, 3.0, 6.0].iter().enumerate().map(|(i, &x)| frame(i, x, 2.0)).collect();
        // Samples 8 cm apart on the wall: denser than the voxels, as at the default stride on a VGA frame.
        let cfg = FrameSelectConfig { stride_px: 2, ..FrameSelectConfig::default() };
        assert_eq!(select_frames(&frames, FramesPerCall::Budget(3), &cfg), vec![0, 3, 4]);
        // Within a larger budget the near-copies still add nothing worth a frame.
        assert_eq!(select_frames(&frames, FramesPerCall::Budget(5), &cfg), (0..5).collect::<Vec<_>>());
        assert_eq!(select_frames(&frames, FramesPerCall::Budget(4), &cfg), vec![0, 3, 4]);
        assert_eq!(select_frames(&frames, FramesPerCall::All, &cfg), (0..5).collect::<Vec<_>>());
        assert_eq!(select_frames(&frames, FramesPerCall::Budget(1), &cfg).len(), 1);
    }

    #[test]
    fn without_depth_frames_are_spaced_in_time() {
        let frames: Vec<Frame> = (0..10).map(|i| frame(i, 0.0, 0.0)).collect();
        let cfg = FrameSelectConfig::default();
        assert_eq!(select_frames(&frames, FramesPerCall::Budget(3), &cfg), vec![0, 5, 9]);
        assert_eq!(select_frames(&frames, FramesPerCall::Budget(1), &cfg), vec![5]);
        assert_eq!(evenly_spaced(10, 4), vec![0, 3, 6, 9]);
    }

    #[test]
    fn budgets_parse() {
        assert_eq!(FramesPerCall::parse("all").unwrap(), FramesPerCall::All);
        assert_eq!(FramesPerCall::parse("4").unwrap(), FramesPerCall::Budget(4));
        assert!(FramesPerCall::parse("0").is_err());
        assert!(FramesPerCall::parse("many").is_err());
        assert_eq!(FramesPerCall::Budget(4).key(), "4");
    }
}
