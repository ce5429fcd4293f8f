//! Negative evidence: an object one chunk saw, that later chunks' views show in plain sight (or see
//! past) without any of their objects landing on it, was likely not there (a hallucination, or a box on something
//! else). ConceptGraphs drops objects detected too few times; this does it only where the later views
//! could have detected it.

use serde::{Deserialize, Serialize};
use zing3d_geometry::Frame;
use zing3d_graph::ObjectNode;

/// Settings of the confirmation of objects by later chunks.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct ConfirmConfig {
    /// Drop unconfirmed objects at all.
    pub enabled: bool,
    /// A chunk shows an object when at least this many of its frames see it.
    pub min_frames: usize,
    /// A frame sees an object when at least this share of its sampled points project into the image
    /// at or before the depth the frame measures there (in plain sight, or seen past: not behind
    /// something).
    pub visible_share: f64,
    /// An object seen by one chunk only is dropped after this many later chunks showed it without
    /// any of their objects landing on it. Two: a VLM misses an object it sees about one time in
    /// ten, twice in a row one time in a hundred.
    pub misses: u32,
}

impl Default for ConfirmConfig {
    fn default() -> Self {
        Self { enabled: true, min_frames: 3, visible_share: 0.5, misses: 2 }
    }
}

impl ConfirmConfig {
    /// Checks ranges.
    ///
    /// # Errors
    /// The first value out of range, named by its path in the settings file.
    pub fn validate(&self) -> Result<(), String> {
        use crate::config::{at_least, share};
        at_least("confirm.min_frames", self.min_frames, 1)?;
        share("confirm.visible_share", self.visible_share)?;
        at_least("confirm.misses", self.misses, 1)?;
        Ok(())
    }
}

/// Most points of an object's cloud tested per frame.
const SAMPLED_POINTS: usize = 64;
/// A point is hidden when the measured depth is nearer than its own by more than `abs + rel * z`.
const SIGHT_ABS_M: f64 = 0.05;
/// Relative part of that tolerance.
const SIGHT_REL: f64 = 0.03;

/// How many of `frames` see `node` in plain sight.
pub(crate) fn frames_seeing(node: &ObjectNode, frames: &[Frame], cfg: &ConfirmConfig) -> usize {
    let points = &node.cloud().points;
    if points.is_empty() {
        return 0;
    }
    let step = (points.len() / SAMPLED_POINTS).max(1);
    let sample: Vec<_> = points.iter().step_by(step).filter(|p| p.iter().all(|v| v.is_finite())).collect();
    if sample.is_empty() {
        return 0;
    }
    frames
        .iter()
        .filter(|f| {
            let camera_from_world = f.world_from_camera.inverse();
            let seen = sample
                .iter()
                .filter(|p| {
                    let pc = camera_from_world * p.cast::<f64>();
                    if pc.z <= 0.1 {
                        return false;
                    }
                    let Some(px) = f.intrinsics.project(&pc) else { return false };
                    let Some((u, v)) = f.intrinsics.pixel_index(&px) else { return false };
                    // On the surface the frame measures there, or in front of it (the frame sees past
                    // the point: nothing is there); not behind it (hidden).
                    f.depth
                        .get(u, v)
                        .is_some_and(|d| d > 0.0 && f64::from(d) >= pc.z - (SIGHT_ABS_M + SIGHT_REL * pc.z))
                })
                .count();
            seen as f64 >= cfg.visible_share * sample.len() as f64
        })
        .count()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::segments::test_scene::{Scene, Solid};
    use zing3d_geometry::nalgebra::Point3;
    use zing3d_geometry::{PointCloud, WorldUp};

    fn node_at(points: Vec<Point3<f32>>) -> ObjectNode {
        ObjectNode::from_cloud("thing", PointCloud::from_points(points), WorldUp::z_up()).unwrap()
    }

    /// Points on the top of a box, 2 cm apart.
    fn top(min: [f32; 2], max: [f32; 2], z: f32) -> Vec<Point3<f32>> {
        let mut out = Vec::new();
        let mut x = min[0];
        while x <= max[0] {
            let mut y = min[1];
            while y <= max[1] {
                out.push(Point3::new(x, y, z));
                y += 0.02;
            }
            x += 0.02;
        }
        out
    }

    #[test]
    fn objects_in_plain_sight_or_seen_past_count_and_hidden_ones_do_not() {
        let scene = Scene::new(vec![
            Solid::new("floor", [-3.0, -1.0, -0.05], [3.0, 4.0, 0.0], [120, 120, 120]),
            Solid::new("wall", [-3.0, 3.0, 0.0], [3.0, 3.05, 2.5], [200, 200, 190]),
            Solid::new("table", [-1.0, 1.2, 0.0], [0.0, 1.8, 0.75], [140, 90, 40]),
        ]);
        let frames = scene.views();
        let cfg = ConfirmConfig::default();
        let table = node_at(top([-0.95, 1.25], [-0.05, 1.75], 0.75));
        assert_eq!(frames_seeing(&table, &frames, &cfg), frames.len());
        // Where the views see past it to the floor and the wall: a thing that is not there is seen
        // not to be there.
        let ghost = node_at(top([0.5, 1.0], [0.9, 1.4], 0.6));
        assert_eq!(frames_seeing(&ghost, &frames, &cfg), frames.len());
        // Behind the wall: hidden, so no evidence either way.
        let hidden = node_at(top([-0.5, 3.5], [0.5, 3.9], 0.5));
        assert_eq!(frames_seeing(&hidden, &frames, &cfg), 0);
    }
}
