//! Geometric checks of the VLM's relations.
//!
//! Each predicate family has a test over the two objects' gravity-aligned boxes, clouds and centroids;
//! heights are measured along the dataset's up axis. Directional predicates (left/right of, in front
//! of, behind) are judged in the camera frame of the chunk that stated them (the middle frame), since
//! that is the viewpoint the VLM spoke from. A relation the geometry cannot judge (semantic predicates
//! such as "used with", or missing geometry) is [`CheckStatus::Indeterminate`].

use serde::{Deserialize, Serialize};
use zing3d_geometry::nalgebra::{Point2, Point3};
use zing3d_geometry::{Pose, WorldUp};
use zing3d_graph::{CheckStatus, ObjectNode};
use zing3d_scene2d::PredicateKind;

/// Tolerances of the checks, metres.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct RelationCheckConfig {
    /// "on top of": the subject's bottom lies within this of the object's top.
    pub support_gap_m: f64,
    /// "next to": closest points at most this far apart are consistent ...
    pub near_m: f64,
    /// ... and farther than this contradicted.
    pub far_m: f64,
    /// "attached to", "leaning against": closest points within this.
    pub contact_m: f64,
    /// Directional predicates need at least this separation to be judged.
    pub direction_margin_m: f64,
}

impl Default for RelationCheckConfig {
    fn default() -> Self {
        Self { support_gap_m: 0.12, near_m: 0.6, far_m: 1.5, contact_m: 0.15, direction_margin_m: 0.05 }
    }
}

impl RelationCheckConfig {
    /// Checks ranges: every tolerance a finite number >= 0, `near_m <= far_m`.
    ///
    /// # Errors
    /// The first value out of range, named by its path in the settings file.
    pub fn validate(&self) -> Result<(), String> {
        use crate::config::{at_most, non_negative};
        non_negative("relations.support_gap_m", self.support_gap_m)?;
        non_negative("relations.near_m", self.near_m)?;
        non_negative("relations.far_m", self.far_m)?;
        at_most("relations.near_m", self.near_m, "relations.far_m", self.far_m)?;
        non_negative("relations.contact_m", self.contact_m)?;
        non_negative("relations.direction_margin_m", self.direction_margin_m)?;
        Ok(())
    }
}

/// Heights (bottom, top) of an object along up, and its footprint, from its gravity box (or its AABB).
fn vertical(o: &ObjectNode, up: &WorldUp) -> (f64, f64) {
    match o.gravity_box() {
        Some(g) => g.vertical_interval(),
        None => {
            let b = o.bbox();
            let corners = [b.min, b.max];
            let hs: Vec<f64> = corners.iter().map(|c| up.height_of(&c.coords)).collect();
            (hs[0].min(hs[1]), hs[0].max(hs[1]))
        }
    }
}

fn horizontal(p: &Point3<f64>, up: &WorldUp) -> Point2<f64> {
    let g = up.gravity_from_world() * p;
    Point2::new(g.x, g.y)
}

/// Horizontal distance between the footprints (0 when they overlap), metres.
fn footprint_gap(a: &ObjectNode, b: &ObjectNode, up: &WorldUp) -> f64 {
    match (a.gravity_box(), b.gravity_box()) {
        (Some(ga), Some(gb)) => {
            if ga.footprint_overlap_area(gb) > 0.0 {
                0.0
            } else {
                // Distance between the boxes with their vertical extents ignored.
                let (a0, a1) = ga.vertical_interval();
                let (b0, b1) = gb.vertical_interval();
                let dz = (a0 - b1).max(b0 - a1).max(0.0);
                (ga.distance_to_box(gb).powi(2) - dz * dz).max(0.0).sqrt()
            }
        }
        _ => (horizontal(&a.centroid(), up) - horizontal(&b.centroid(), up)).norm(),
    }
}

/// Checks one predicate between two objects. `closest_m` is their closest-point distance;
/// `camera` is the `world_from_camera` of the viewpoint the relation was stated from.
pub fn check_predicate(
    predicate: &str,
    subject: &ObjectNode,
    object: &ObjectNode,
    closest_m: f64,
    up: &WorldUp,
    camera: Option<&Pose>,
    cfg: &RelationCheckConfig,
) -> CheckStatus {
    use CheckStatus::{Consistent, Contradicted, Indeterminate};
    let kind = PredicateKind::of(predicate);
    let (s0, s1) = vertical(subject, up);
    let (o0, o1) = vertical(object, up);
    let (sc, oc) = (up.height_of(&subject.centroid().coords), up.height_of(&object.centroid().coords));
    let gap = footprint_gap(subject, object, up);
    let judge = |ok: bool, bad: bool| {
        if ok {
            Consistent
        } else if bad {
            Contradicted
        } else {
            Indeterminate
        }
    };
    match kind {
        PredicateKind::OnTopOf => {
            let resting = (s0 - o1).abs() <= cfg.support_gap_m
                || (s0 >= o0 && s0 <= o1 + cfg.support_gap_m && sc > o1 - cfg.support_gap_m);
            judge(resting && gap <= 0.05, sc < oc || gap > 0.3 || s0 > o1 + 0.5)
        }
        PredicateKind::Under => judge(s1 <= o0 + cfg.support_gap_m && gap <= 0.05, sc > oc),
        PredicateKind::Above => judge(s0 >= o1 - cfg.support_gap_m, sc < oc),
        PredicateKind::Below => judge(s1 <= o0 + cfg.support_gap_m, sc > oc),
        PredicateKind::Inside => {
            let inside = object.bbox().inflated(0.05).contains(&subject.centroid());
            judge(inside, closest_m.is_finite() && closest_m > 0.3)
        }
        PredicateKind::Contains => {
            let contains = subject.bbox().inflated(0.05).contains(&object.centroid());
            judge(contains, closest_m.is_finite() && closest_m > 0.3)
        }
        PredicateKind::Near => {
            if !closest_m.is_finite() {
                return Indeterminate;
            }
            judge(closest_m <= cfg.near_m, closest_m > cfg.far_m)
        }
        PredicateKind::Contact => {
            if !closest_m.is_finite() {
                return Indeterminate;
            }
            judge(closest_m <= cfg.contact_m, closest_m > 0.5)
        }
        PredicateKind::LeftOf | PredicateKind::RightOf | PredicateKind::InFrontOf | PredicateKind::Behind => {
            let Some(world_from_camera) = camera else { return Indeterminate };
            let camera_from_world = world_from_camera.inverse();
            let (ps, po) = (camera_from_world * subject.centroid(), camera_from_world * object.centroid());
            // OpenCV camera axes: x right, z forward (depth).
            let d = match kind {
                PredicateKind::LeftOf => po.x - ps.x,
                PredicateKind::RightOf => ps.x - po.x,
                PredicateKind::InFrontOf => po.z - ps.z,
                _ => ps.z - po.z,
            };
            judge(d > cfg.direction_margin_m, d < -cfg.direction_margin_m)
        }
        PredicateKind::Semantic => Indeterminate,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use zing3d_geometry::nalgebra::Point3 as P3;
    use zing3d_geometry::{PointCloud, WorldUp};

    fn cube(c: [f32; 3], half: [f32; 3]) -> ObjectNode {
        let mut pts = Vec::new();
        for i in 0..=6 {
            for j in 0..=6 {
                for k in 0..=6 {
                    let f = |t: usize, a: usize| c[a] - half[a] + 2.0 * half[a] * t as f32 / 6.0;
                    pts.push(P3::new(f(i, 0), f(j, 1), f(k, 2)));
                }
            }
        }
        ObjectNode::from_cloud("x", PointCloud::from_points(pts), WorldUp::z_up()).unwrap()
    }

    #[test]
    fn vase_on_cabinet_and_not_under_it() {
        let up = WorldUp::z_up();
        let cabinet = cube([0.0, 0.0, 0.25], [0.6, 0.2, 0.25]);
        let vase = cube([0.3, 0.0, 0.6], [0.05, 0.05, 0.1]);
        let cfg = RelationCheckConfig::default();
        assert_eq!(
            check_predicate("on top of", &vase, &cabinet, 0.0, &up, None, &cfg),
            CheckStatus::Consistent
        );
        assert_eq!(
            check_predicate("on top of", &cabinet, &vase, 0.0, &up, None, &cfg),
            CheckStatus::Contradicted
        );
        assert_eq!(check_predicate("under", &cabinet, &vase, 0.0, &up, None, &cfg), CheckStatus::Consistent);
        assert_eq!(check_predicate("above", &vase, &cabinet, 0.0, &up, None, &cfg), CheckStatus::Consistent);
        assert_eq!(
            check_predicate("used with", &vase, &cabinet, 0.0, &up, None, &cfg),
            CheckStatus::Indeterminate
        );
        let far_vase = cube([3.0, 0.0, 0.6], [0.05, 0.05, 0.1]);
        assert_eq!(
            check_predicate("on top of", &far_vase, &cabinet, 2.3, &up, None, &cfg),
            CheckStatus::Contradicted
        );
        assert_eq!(
            check_predicate("next to", &far_vase, &cabinet, 2.3, &up, None, &cfg),
            CheckStatus::Contradicted
        );
        assert_eq!(
            check_predicate("next to", &vase, &cabinet, 0.1, &up, None, &cfg),
            CheckStatus::Consistent
        );
    }

    #[test]
    fn left_and_right_are_judged_from_the_camera() {
        let up = WorldUp::z_up();
        let cfg = RelationCheckConfig::default();
        // Camera at the origin looking along world +y, OpenCV axes: camera x = world x, camera z = world y.
        let camera = zing3d_geometry::world_from_camera_cv(
            &zing3d_geometry::nalgebra::Matrix4::new(
                1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, -1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0,
            ),
            zing3d_geometry::CameraConvention::OpenCv,
        )
        .unwrap();
        let a = cube([-1.0, 3.0, 0.5], [0.2; 3]);
        let b = cube([1.0, 3.0, 0.5], [0.2; 3]);
        assert_eq!(
            check_predicate("left of", &a, &b, 1.6, &up, Some(&camera), &cfg),
            CheckStatus::Consistent
        );
        assert_eq!(
            check_predicate("right of", &a, &b, 1.6, &up, Some(&camera), &cfg),
            CheckStatus::Contradicted
        );
        assert_eq!(check_predicate("left of", &a, &b, 1.6, &up, None, &cfg), CheckStatus::Indeterminate);
        let near = cube([0.0, 2.0, 0.5], [0.2; 3]);
        assert_eq!(
            check_predicate("in front of", &near, &a, 1.0, &up, Some(&camera), &cfg),
            CheckStatus::Consistent
        );
        assert_eq!(PredicateKind::of("to the left of"), PredicateKind::LeftOf);
    }

    #[test]
    fn relation_settings_out_of_range_are_refused_by_their_path() {
        let e = RelationCheckConfig { near_m: 2.0, ..Default::default() }.validate().unwrap_err();
        assert_eq!(e, "relations.near_m must be <= relations.far_m (1.5), got 2");
        crate::config::assert_refuses(
            RelationCheckConfig::validate,
            &[
                ("relations.near_m", &|c| c.near_m = f64::NAN),
                ("relations.far_m", &|c| c.far_m = -1.0),
                ("relations.contact_m", &|c| c.contact_m = -0.1),
                ("relations.support_gap_m", &|c| c.support_gap_m = f64::INFINITY),
            ],
        );
    }
}
