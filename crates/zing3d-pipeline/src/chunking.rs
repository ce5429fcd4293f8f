//! Where chunks are cut: every [`crate::BuildOptions::chunk_size`] frames (the paper's way), or by
//! motion, when the view has moved away from the chunk's first frame.
//!
//! By motion, a chunk closes before the first frame whose view overlaps the chunk's first view by
//! less than `min_overlap`, or when it holds `chunk_size` frames. The overlap is measured from the
//! poses alone, before any image is read, so that chunks are known up front (and a resumed run cuts
//! them the same way): an 8 x 6 grid of the first view's pixels is placed at [`NOMINAL_DEPTH_M`] in
//! front of its camera, and the overlap is the share of those points a later camera sees inside its
//! image. A slow pan makes long chunks (fewer calls, less prompt text per frame), a fast turn short
//! ones (every chunk's frames show one place, which the VLM's cross-view association needs).

use serde::{Deserialize, Serialize};
use zing3d_datasets::{FrameEntry, SelectedFrame};
use zing3d_geometry::{PinholeIntrinsics, Pose};

/// Depth at which the first view's grid is placed, metres: a room's typical viewing distance.
pub const NOMINAL_DEPTH_M: f64 = 2.5;

/// How chunks are cut.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Chunking {
    /// Every `chunk_size` frames.
    Fixed,
    /// When the view overlaps the chunk's first by less than `min_overlap` (0..1), and at most
    /// `chunk_size` frames.
    Motion {
        /// Least overlap with the chunk's first view.
        min_overlap: f64,
    },
}

impl Chunking {
    /// Default overlap of `motion`.
    pub const DEFAULT_MIN_OVERLAP: f64 = 0.5;

    /// Parses `fixed`, `motion` or `motion:OVERLAP`.
    ///
    /// # Errors
    /// A message for anything else.
    pub fn parse(s: &str) -> Result<Self, String> {
        let s = s.trim();
        match s {
            "fixed" => Ok(Self::Fixed),
            "motion" => Ok(Self::Motion { min_overlap: Self::DEFAULT_MIN_OVERLAP }),
            _ => match s.strip_prefix("motion:").map(str::parse::<f64>) {
                Some(Ok(v)) if v > 0.0 && v < 1.0 => Ok(Self::Motion { min_overlap: v }),
                _ => Err(format!(
                    "chunking must be `fixed`, `motion` or `motion:OVERLAP` (0 < OVERLAP < 1), not `{s}`"
                )),
            },
        }
    }

    /// `fixed` or `motion:OVERLAP`.
    #[must_use]
    pub fn key(&self) -> String {
        match self {
            Self::Fixed => "fixed".into(),
            Self::Motion { min_overlap } => format!("motion:{min_overlap}"),
        }
    }
}

/// Share of `first`'s view (its pixel grid at [`NOMINAL_DEPTH_M`]) that `later` sees.
#[must_use]
pub fn view_overlap(intrinsics: &PinholeIntrinsics, first: &Pose, later: &Pose) -> f64 {
    let (w, h) = (f64::from(intrinsics.width), f64::from(intrinsics.height));
    let later_from_world = later.inverse();
    let (cols, rows) = (8u32, 6u32);
    let mut seen = 0u32;
    for r in 0..rows {
        for c in 0..cols {
            let u = (f64::from(c) + 0.5) * w / f64::from(cols);
            let v = (f64::from(r) + 0.5) * h / f64::from(rows);
            let p_world = first * intrinsics.unproject(u, v, NOMINAL_DEPTH_M);
            let p_later = later_from_world * p_world;
            if let Some(px) = intrinsics.project(&p_later)
                && p_later.z > 0.1
                && (0.0..w).contains(&px.x)
                && (0.0..h).contains(&px.y)
            {
                seen += 1;
            }
        }
    }
    f64::from(seen) / f64::from(cols * rows)
}

/// The chunks of `selection` (frames in order, gaps included) under `chunking`, at most `chunk_size`
/// frames each. A gap, or a frame without a pose, stays in the chunk it falls in.
#[must_use]
pub fn cut_chunks<'a>(
    selection: &[SelectedFrame<'a>],
    entries: &[FrameEntry],
    intrinsics: &PinholeIntrinsics,
    chunk_size: usize,
    chunking: Chunking,
) -> Vec<Vec<SelectedFrame<'a>>> {
    let size = chunk_size.max(1);
    let Chunking::Motion { min_overlap } = chunking else {
        return selection.chunks(size).map(<[SelectedFrame<'_>]>::to_vec).collect();
    };
    let pose_of = |s: &SelectedFrame<'_>| match s {
        SelectedFrame::Indexed(i) => entries.get(*i).and_then(|e| e.pose.as_ref().ok()),
        SelectedFrame::Skipped(_) => None,
    };
    let mut chunks: Vec<Vec<SelectedFrame<'a>>> = Vec::new();
    let mut current: Vec<SelectedFrame<'a>> = Vec::new();
    let mut anchor: Option<&Pose> = None;
    for slot in selection {
        let pose = pose_of(slot);
        let moved = match (anchor, pose) {
            (Some(a), Some(p)) => view_overlap(intrinsics, a, p) < min_overlap,
            _ => false,
        };
        if !current.is_empty() && (current.len() >= size || moved) {
            chunks.push(std::mem::take(&mut current));
            anchor = None;
        }
        if anchor.is_none() {
            anchor = pose;
        }
        current.push(*slot);
    }
    if !current.is_empty() {
        chunks.push(current);
    }
    chunks
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;
    use zing3d_geometry::nalgebra::{Translation3, UnitQuaternion, Vector3};

    fn intrinsics() -> PinholeIntrinsics {
        PinholeIntrinsics::new(640, 480, 525.0, 525.0, 319.5, 239.5).unwrap()
    }

    /// A camera at the origin turned `yaw_deg` about the vertical (camera y) axis.
    fn turned(yaw_deg: f64) -> Pose {
        Pose::from_parts(
            Translation3::new(0.0, 0.0, 0.0),
            UnitQuaternion::from_axis_angle(&Vector3::y_axis(), yaw_deg.to_radians()),
        )
    }

    fn entry(i: usize, pose: Pose) -> FrameEntry {
        FrameEntry {
            name: format!("{i:05}"),
            source_index: i,
            timestamp_s: None,
            color_path: "c.png".into(),
            depth_path: "d.png".into(),
            instance_path: None,
            pose: Ok(pose),
        }
    }

    #[test]
    fn overlap_falls_as_the_view_turns() {
        let k = intrinsics();
        assert!((view_overlap(&k, &turned(0.0), &turned(0.0)) - 1.0).abs() < 1e-12);
        let o20 = view_overlap(&k, &turned(0.0), &turned(20.0));
        let o40 = view_overlap(&k, &turned(0.0), &turned(40.0));
        assert!(o20 > 0.5 && o20 < 1.0 && o40 < 0.5, "{o20} {o40}");
        assert_eq!(view_overlap(&k, &turned(0.0), &turned(180.0)), 0.0);
    }

    #[test]
    fn motion_cuts_where_the_view_turns_away_and_fixed_every_n() {
        // Twelve frames still, a fast turn of 40 degrees a frame, then still again.
        let yaws: Vec<f64> =
            (0..12).map(|_| 0.0).chain([40.0, 80.0, 120.0]).chain((0..5).map(|_| 120.0)).collect();
        let entries: Vec<FrameEntry> = yaws.iter().enumerate().map(|(i, &y)| entry(i, turned(y))).collect();
        let selection: Vec<SelectedFrame<'_>> = (0..entries.len()).map(SelectedFrame::Indexed).collect();
        let k = intrinsics();
        let lens = |c: Vec<Vec<SelectedFrame<'_>>>| c.iter().map(Vec::len).collect::<Vec<_>>();
        assert_eq!(lens(cut_chunks(&selection, &entries, &k, 10, Chunking::Fixed)), vec![10, 10]);
        let motion = Chunking::Motion { min_overlap: 0.5 };
        // Capped at 10: the still run in two, each turning frame alone, the last still run whole.
        assert_eq!(lens(cut_chunks(&selection, &entries, &k, 10, motion)), vec![10, 2, 1, 1, 6]);
        assert_eq!(lens(cut_chunks(&selection, &entries, &k, 30, motion)), vec![12, 1, 1, 6]);
    }

    #[test]
    fn chunkings_parse() {
        assert_eq!(Chunking::parse("fixed").unwrap(), Chunking::Fixed);
        assert_eq!(Chunking::parse("motion").unwrap(), Chunking::Motion { min_overlap: 0.5 });
        assert_eq!(Chunking::parse("motion:0.3").unwrap().key(), "motion:0.3");
        assert!(Chunking::parse("motion:1.5").is_err() && Chunking::parse("wavy").is_err());
    }
}
