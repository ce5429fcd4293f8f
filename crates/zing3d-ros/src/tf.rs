//! The TF tree in time: static and dynamic `parent_from_child` edges, looked up between any two
//! connected frames at a stamp, interpolating between the samples around it (linear in translation,
//! spherical in rotation), as tf2 does.

use std::collections::{BTreeMap, BTreeSet};

use zing3d_geometry::{Pose, interpolate_pose, pose_from_translation_quaternion};

use crate::msgs::Transform;

/// One frame's edge to its parent.
#[derive(Debug, Clone, Default)]
struct Edge {
    parent: String,
    /// A static transform (from `/tf_static`), valid at every time.
    fixed: Option<Pose>,
    /// Dynamic samples, `(stamp_ns, parent_from_child)`, sorted by stamp once the buffer is complete.
    samples: Vec<(i64, Pose)>,
}

/// A buffer of transforms, filled once and then looked up.
#[derive(Debug, Clone, Default)]
pub struct TfBuffer {
    edges: BTreeMap<String, Edge>,
    sorted: bool,
    /// Transforms refused: a non-finite or absurd value, or a second parent for a frame.
    pub rejected: usize,
    /// The first refusal, for the run report.
    pub first_rejection: Option<String>,
    /// The latest refusal.
    pub last_rejection: Option<String>,
}

/// Why a lookup failed.
#[derive(Debug, Clone, PartialEq)]
pub enum LookupError {
    /// The frame never appears in the tree.
    UnknownFrame(String),
    /// The two frames are in trees that do not connect.
    NotConnected {
        /// The frame looked up in.
        target: String,
        /// The frame looked up.
        source: String,
    },
    /// An edge has no sample near enough to the stamp.
    Extrapolation {
        /// The edge's parent and child.
        edge: String,
        /// How far the stamp lies outside the edge's samples, milliseconds.
        gap_ms: f64,
    },
}

impl std::fmt::Display for LookupError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Self::UnknownFrame(frame) => write!(f, "frame {frame:?} is not in the TF tree"),
            Self::NotConnected { target, source } => {
                write!(f, "no chain of transforms connects {target:?} and {source:?}")
            }
            Self::Extrapolation { edge, gap_ms } => {
                write!(
                    f,
                    "the transform {edge} is {gap_ms:.1} ms away from the nearest sample (extrapolation)"
                )
            }
        }
    }
}

impl TfBuffer {
    /// Adds `parent_from_child`; a static one holds at every time. A refused transform is counted.
    pub fn insert(
        &mut self,
        parent: &str,
        child: &str,
        stamp_ns: i64,
        transform: &Transform,
        is_static: bool,
    ) {
        let pose = match pose_from_translation_quaternion(transform.translation, transform.rotation_xyzw) {
            Ok(p) => p,
            Err(e) => return self.reject(format!("{parent} -> {child} at {stamp_ns} ns: {e}")),
        };
        if parent.is_empty() || child.is_empty() || parent == child {
            return self.reject(format!("a transform from {parent:?} to {child:?} names no two frames"));
        }
        let edge = self
            .edges
            .entry(child.to_owned())
            .or_insert_with(|| Edge { parent: parent.to_owned(), ..Edge::default() });
        if edge.parent != parent {
            let message =
                format!("{child:?} has parent {:?} and also {parent:?}; the second is ignored", edge.parent);
            return self.reject(message);
        }
        if is_static {
            edge.fixed = Some(pose);
        } else {
            edge.samples.push((stamp_ns, pose));
            self.sorted = false;
        }
    }

    fn reject(&mut self, message: String) {
        self.rejected += 1;
        self.first_rejection.get_or_insert_with(|| message.clone());
        self.last_rejection = Some(message);
    }

    /// Sorts the samples; call once everything is inserted (lookups do it when needed).
    pub fn finish(&mut self) {
        if !self.sorted {
            for edge in self.edges.values_mut() {
                edge.samples.sort_by_key(|(t, _)| *t);
            }
            self.sorted = true;
        }
    }

    /// Every frame the tree names.
    pub fn frames(&self) -> BTreeSet<String> {
        self.edges.iter().flat_map(|(child, e)| [child.clone(), e.parent.clone()]).collect()
    }

    /// Whether `frame` appears in the tree.
    pub fn has_frame(&self, frame: &str) -> bool {
        self.edges.contains_key(frame) || self.edges.values().any(|e| e.parent == frame)
    }

    /// The frames from `frame` up to its root, `frame` first.
    fn chain(&self, frame: &str) -> Vec<String> {
        let mut out = vec![frame.to_owned()];
        while let Some(edge) = self.edges.get(out.last().map_or("", String::as_str)) {
            if out.contains(&edge.parent) || out.len() > 1000 {
                break;
            }
            out.push(edge.parent.clone());
        }
        out
    }

    /// The root of `frame`'s tree.
    pub fn root_of(&self, frame: &str) -> String {
        self.chain(frame).pop().unwrap_or_default()
    }

    fn edge_at(&self, child: &str, stamp_ns: i64, tolerance_ns: i64) -> Result<Pose, LookupError> {
        let edge = &self.edges[child];
        if let Some(fixed) = edge.fixed
            && edge.samples.is_empty()
        {
            return Ok(fixed);
        }
        let s = &edge.samples;
        let name = || format!("{} -> {child}", edge.parent);
        let after = s.partition_point(|(t, _)| *t < stamp_ns);
        if after < s.len() && s[after].0 == stamp_ns {
            return Ok(s[after].1);
        }
        match (after.checked_sub(1).map(|i| s[i]), s.get(after)) {
            (Some((t0, a)), Some(&(t1, b))) => {
                let w = stamp_ns.abs_diff(t0) as f64 / t1.abs_diff(t0) as f64;
                Ok(interpolate_pose(&a, &b, w))
            }
            (Some((t, p)), None) | (None, Some(&(t, p))) => {
                let gap = stamp_ns.abs_diff(t);
                if gap <= tolerance_ns.unsigned_abs() {
                    Ok(p)
                } else {
                    Err(LookupError::Extrapolation { edge: name(), gap_ms: gap as f64 / 1e6 })
                }
            }
            (None, None) => Err(LookupError::Extrapolation { edge: name(), gap_ms: f64::INFINITY }),
        }
    }

    /// `ancestor_from_frame` along `chain` (which starts at the frame) up to `ancestor`.
    fn up_to(
        &self,
        chain: &[String],
        ancestor: &str,
        stamp_ns: i64,
        tolerance_ns: i64,
    ) -> Result<Pose, LookupError> {
        let mut ancestor_from_frame = Pose::identity();
        for child in chain.iter().take_while(|f| f.as_str() != ancestor) {
            ancestor_from_frame = self.edge_at(child, stamp_ns, tolerance_ns)? * ancestor_from_frame;
        }
        Ok(ancestor_from_frame)
    }

    /// `target_from_source` at `stamp_ns`; a dynamic edge may be read up to `tolerance_ns` beyond its
    /// first or last sample.
    ///
    /// # Errors
    /// A [`LookupError`] saying which frame or edge is missing.
    pub fn lookup(
        &mut self,
        target: &str,
        source: &str,
        stamp_ns: i64,
        tolerance_ns: i64,
    ) -> Result<Pose, LookupError> {
        self.finish();
        for frame in [target, source] {
            if !self.has_frame(frame) {
                return Err(LookupError::UnknownFrame(frame.to_owned()));
            }
        }
        let up_source = self.chain(source);
        let up_target = self.chain(target);
        let common = up_source
            .iter()
            .find(|f| up_target.contains(f))
            .ok_or_else(|| LookupError::NotConnected {
                target: target.to_owned(),
                source: source.to_owned(),
            })?
            .clone();
        let common_from_source = self.up_to(&up_source, &common, stamp_ns, tolerance_ns)?;
        let common_from_target = self.up_to(&up_target, &common, stamp_ns, tolerance_ns)?;
        Ok(common_from_target.inverse() * common_from_source)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{UnitQuaternion, Vector3};

    fn t(x: f64, y: f64, z: f64, yaw: f64) -> Transform {
        let q = UnitQuaternion::from_euler_angles(0.0, 0.0, yaw);
        Transform { translation: [x, y, z], rotation_xyzw: [q.i, q.j, q.k, q.w] }
    }

    const OPTICAL: Transform =
        Transform { translation: [0.0, 0.0, 0.0], rotation_xyzw: [-0.5, 0.5, -0.5, 0.5] };

    fn tree() -> TfBuffer {
        let mut tf = TfBuffer::default();
        tf.insert("map", "odom", 0, &t(1.0, 0.0, 0.0, 0.0), false);
        tf.insert("map", "odom", 2_000_000_000, &t(1.0, 0.0, 0.0, 0.0), false);
        tf.insert("odom", "base_link", 0, &t(0.0, 0.0, 0.0, 0.0), false);
        tf.insert("odom", "base_link", 1_000_000_000, &t(2.0, 0.0, 0.0, std::f64::consts::FRAC_PI_2), false);
        tf.insert("base_link", "camera_link", 0, &t(0.1, 0.0, 1.0, 0.0), true);
        tf.insert("camera_link", "camera_optical", 0, &OPTICAL, true);
        tf
    }

    #[test]
    fn a_chain_through_static_and_dynamic_edges_composes_and_interpolates() {
        let mut tf = tree();
        let at_end = tf.lookup("map", "camera_link", 1_000_000_000, 0).expect("connected");
        // base at (3, 0, 0) facing +y: the camera link 0.1 ahead (along +y), 1 m up.
        assert!((at_end.translation.vector - Vector3::new(3.0, 0.1, 1.0)).norm() < 1e-12);
        let half = tf.lookup("map", "base_link", 500_000_000, 0).expect("interpolated");
        assert!((half.translation.vector - Vector3::new(2.0, 0.0, 0.0)).norm() < 1e-12);
        assert!((half.rotation.angle() - std::f64::consts::FRAC_PI_4).abs() < 1e-12);
        // The optical frame looks along the link's x: its z axis is the link's x.
        let optical = tf.lookup("camera_link", "camera_optical", 0, 0).expect("static");
        assert!((optical.rotation * Vector3::z() - Vector3::x()).norm() < 1e-12);
        assert!((optical.rotation * Vector3::x() + Vector3::y()).norm() < 1e-12);
        // Looked up the other way round, the inverse.
        let back = tf.lookup("camera_link", "map", 1_000_000_000, 0).expect("inverse");
        assert!((back * at_end).translation.vector.norm() < 1e-12);
    }

    #[test]
    fn missing_frames_gaps_and_extrapolation_are_named() {
        let mut tf = tree();
        assert_eq!(tf.lookup("map", "lidar", 0, 0), Err(LookupError::UnknownFrame("lidar".into())));
        let late =
            tf.lookup("map", "base_link", 1_050_000_000, 20_000_000).expect_err("beyond the last sample");
        assert!(
            matches!(&late, LookupError::Extrapolation { edge, .. } if edge == "odom -> base_link"),
            "{late}"
        );
        assert!(tf.lookup("map", "base_link", 1_010_000_000, 20_000_000).is_ok(), "within tolerance");
        tf.insert("world", "other", 0, &t(0.0, 0.0, 0.0, 0.0), true);
        assert!(matches!(tf.lookup("map", "other", 0, 0), Err(LookupError::NotConnected { .. })));
        assert_eq!(tf.root_of("camera_optical"), "map");
    }

    #[test]
    fn bad_transforms_and_second_parents_are_refused_and_counted() {
        let mut tf = tree();
        tf.insert(
            "map",
            "x",
            0,
            &Transform { translation: [f64::NAN, 0.0, 0.0], rotation_xyzw: [0.0, 0.0, 0.0, 1.0] },
            false,
        );
        tf.insert("map", "y", 0, &Transform { translation: [0.0; 3], rotation_xyzw: [0.0; 4] }, false);
        tf.insert("somewhere", "base_link", 0, &t(0.0, 0.0, 0.0, 0.0), false);
        assert_eq!(tf.rejected, 3);
        assert!(tf.first_rejection.as_deref().is_some_and(|m| m.contains("map -> x")));
        assert_eq!(tf.root_of("base_link"), "map");
    }
}
