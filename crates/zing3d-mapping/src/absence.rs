//! Evidence of absence: an object of the graph that a chunk's views look at and see through (the
//! depth they measure lies clearly beyond the object's surface, unhidden by anything nearer) is not
//! there any more. Past [`AbsenceConfig::views`] such views, never undone by a view that sees the
//! object in place, it is marked removed (`ObjectNode::removed`, kept in the graph with its last
//! sighting); seen again in place, by the engine's association or by depth, it is present again.
//! A revisit moves, removes and adds objects (`zing3d synth --revisit`); the map should notice.

use serde::{Deserialize, Serialize};
use zing3d_geometry::Frame;
use zing3d_graph::ObjectNode;

/// Settings of the evidence of absence.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct AbsenceConfig {
    /// Mark objects removed at all.
    pub enabled: bool,
    /// Views that see through an object (none seeing it in place since) to mark it removed. Several:
    /// never one noisy frame.
    pub views: u32,
    /// A view decides only on at least this many of the object's sampled points in its image,
    /// unhidden, within its depth range.
    pub min_points: usize,
    /// A view sees through the object when at least this share of the points it decides on lie
    /// before the measured depth by more than the tolerance ...
    pub through_share: f64,
    /// ... and sees it in place when at least this share lie on the measured depth (within it), and
    /// no fewer than it sees through.
    pub in_place_share: f64,
    /// Depth tolerance, metres: this, plus [`AbsenceConfig::tolerance_per_m2`] times the square of
    /// the depth (the sensor's axial noise grows so, Nguyen et al. 2012), plus the graph's voxel size.
    pub tolerance_m: f64,
    /// The part of the tolerance that grows with the square of the depth, metres per square metre.
    pub tolerance_per_m2: f64,
    /// Only points between this and [`AbsenceConfig::max_depth_m`] from the camera decide, metres.
    pub min_depth_m: f64,
    /// The farthest deciding depth, metres.
    pub max_depth_m: f64,
    /// Structure's band for the judging, metres: an object's points within this of the floor, the
    /// ceiling or a wall line say nothing of it (they may be the wall its node took in, or the wall
    /// behind it), and a measured depth there explains a view seeing through it. Wider than the
    /// structure model's own margin: sensor noise at 3-5 m scatters a wall's points by several
    /// centimetres either side of its face.
    pub structure_band_m: f64,
    /// Link moves: a node of an earlier visit that vanished (marked removed, or seen through by
    /// [`AbsenceConfig::move_views`] views) and a new node like it are one object, moved.
    pub moves: bool,
    /// Views that see through a vanished node to link it to a new node like it: fewer than
    /// [`AbsenceConfig::views`], since the new node explains the absence.
    pub move_views: u32,
    /// A move within this (horizontally, metres) is linked whenever the labels and sizes agree; a
    /// farther one only when the two are the only vanished and new objects of their kind.
    pub move_near_m: f64,
    /// Nearer than this (metres) it is the same place, not a move.
    pub move_min_m: f64,
    /// A new node takes part in moves and additions once this many chunks saw it (one chunk's
    /// object may be a hallucination that confirmation drops).
    pub change_min_chunks: usize,
    /// Mark new nodes as added where at least this share of their footprint cells were free floor
    /// in the earlier visits (`0` never marks).
    pub added_free_share: f64,
    /// Free floor for additions: nothing stood there between this ...
    pub added_step_m: f64,
    /// ... and this height above the floor, metres.
    pub added_height_m: f64,
}

impl Default for AbsenceConfig {
    fn default() -> Self {
        Self {
            enabled: true,
            views: 4,
            min_points: 20,
            through_share: 0.7,
            in_place_share: 0.4,
            tolerance_m: 0.05,
            tolerance_per_m2: 0.01,
            min_depth_m: 0.3,
            max_depth_m: 4.5,
            structure_band_m: 0.1,
            moves: true,
            move_views: 2,
            move_near_m: 3.0,
            move_min_m: 0.3,
            change_min_chunks: 1,
            added_free_share: 0.6,
            added_step_m: 0.08,
            added_height_m: 1.8,
        }
    }
}

impl AbsenceConfig {
    /// Checks ranges.
    ///
    /// # Errors
    /// The first value out of range, named by its path in the settings file.
    pub fn validate(&self) -> Result<(), String> {
        use crate::config::{at_least, non_negative, share};
        at_least("absence.views", self.views, 1)?;
        at_least("absence.min_points", self.min_points, 1)?;
        share("absence.through_share", self.through_share)?;
        share("absence.in_place_share", self.in_place_share)?;
        non_negative("absence.tolerance_m", self.tolerance_m)?;
        non_negative("absence.tolerance_per_m2", self.tolerance_per_m2)?;
        non_negative("absence.min_depth_m", self.min_depth_m)?;
        non_negative("absence.structure_band_m", self.structure_band_m)?;
        at_least("absence.move_views", self.move_views, 1)?;
        non_negative("absence.move_near_m", self.move_near_m)?;
        non_negative("absence.move_min_m", self.move_min_m)?;
        at_least("absence.change_min_chunks", self.change_min_chunks, 1)?;
        share("absence.added_free_share", self.added_free_share)?;
        non_negative("absence.added_step_m", self.added_step_m)?;
        if self.added_height_m.partial_cmp(&self.added_step_m) != Some(std::cmp::Ordering::Greater) {
            return Err(format!(
                "absence.added_height_m must exceed absence.added_step_m ({}), not {}",
                self.added_step_m, self.added_height_m
            ));
        }
        // NaN fails too.
        if self.max_depth_m.partial_cmp(&self.min_depth_m) != Some(std::cmp::Ordering::Greater) {
            return Err(format!(
                "absence.max_depth_m must exceed absence.min_depth_m ({}), not {}",
                self.min_depth_m, self.max_depth_m
            ));
        }
        Ok(())
    }
}

/// What one view says of an object.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Sight {
    /// Its surface is where the view measures depth.
    InPlace,
    /// The view sees through where it was.
    Through,
    /// Out of view, hidden, too far, or unclear.
    Silent,
}

/// Most points of an object's cloud tested per view.
const SAMPLED_POINTS: usize = 256;

/// A view of the chunk with its pose inverted once for every object it is asked about.
pub(crate) struct View<'a> {
    frame: &'a Frame,
    camera_from_world: zing3d_geometry::Pose,
}

impl<'a> View<'a> {
    pub(crate) fn new(frame: &'a Frame) -> Self {
        Self { frame, camera_from_world: frame.world_from_camera.inverse() }
    }
}

/// The points of a node that views judge: up to [`SAMPLED_POINTS`] of its cloud, without those on
/// another kind of object's surface (`shared`): a chair's node grown onto the table beside it sees
/// the table top in place wherever the chair went, and that says nothing of the chair. (Points on a
/// like object's surface are judged: the two nodes may be one object.)
pub(crate) struct Judged {
    points: Vec<zing3d_geometry::nalgebra::Point3<f32>>,
    size_m: f64,
}

impl Judged {
    pub(crate) fn new(
        node: &ObjectNode,
        min_points: usize,
        shared: &mut dyn FnMut(&zing3d_geometry::nalgebra::Point3<f32>) -> bool,
    ) -> Self {
        let extent = node.bbox().extent();
        let cloud = &node.cloud().points;
        let step = cloud.len().div_ceil(SAMPLED_POINTS).max(1);
        let sampled: Vec<_> =
            cloud.iter().step_by(step).filter(|p| p.iter().all(|v| v.is_finite())).copied().collect();
        let own: Vec<_> = sampled.iter().filter(|p| !shared(p)).copied().collect();
        // Too little of its own for any view to decide on (a cup whose table's node took in its
        // surface): judged on all of it, as if nothing were shared.
        let points = if own.len() >= min_points { own } else { sampled };
        Self { points, size_m: extent.x.max(extent.y).max(extent.z) }
    }
}

/// What `view` says of a node, from its [`Judged`] points.
///
/// A point is seen through only where what the view measures behind it is explained: `explained`
/// says so of the measured world point (the floor, a wall, another object of the map), or it lies
/// beyond the object by more than the object's size. Seeing an unmapped surface just behind the
/// object's points is no evidence: those points may float before the object itself (mask bleed of a
/// node grounded short of its object), which is still there.
pub(crate) fn sight(
    judged: &Judged,
    view: &View<'_>,
    cfg: &AbsenceConfig,
    voxel_m: f64,
    explained: &dyn Fn(&zing3d_geometry::nalgebra::Point3<f64>) -> bool,
) -> Sight {
    let size_m = judged.size_m;
    let (frame, camera_from_world) = (view.frame, &view.camera_from_world);
    let (mut through, mut in_place, mut decided) = (0usize, 0usize, 0usize);
    for p in &judged.points {
        let pc = camera_from_world * p.cast::<f64>();
        if !(cfg.min_depth_m..=cfg.max_depth_m).contains(&pc.z) {
            continue;
        }
        let Some(px) = frame.intrinsics.project(&pc) else { continue };
        let Some((u, v)) = frame.intrinsics.pixel_index(&px) else { continue };
        let Some(d) = frame.depth.get(u, v).filter(|d| *d > 0.0 && d.is_finite()) else { continue };
        let (d, z) = (f64::from(d), pc.z);
        let tol = cfg.tolerance_m + cfg.tolerance_per_m2 * z * z + voxel_m;
        if d < z - tol {
            // Something nearer hides the point: no evidence either way.
            continue;
        }
        if d > z + tol {
            let measured =
                frame.world_from_camera * frame.intrinsics.unproject(f64::from(u), f64::from(v), d);
            if d > z + tol + size_m || explained(&measured) {
                decided += 1;
                through += 1;
            }
        } else {
            decided += 1;
            in_place += 1;
        }
    }
    if decided < cfg.min_points {
        return Sight::Silent;
    }
    let n = decided as f64;
    if through as f64 >= cfg.through_share * n {
        Sight::Through
    } else if in_place as f64 >= cfg.in_place_share * n && in_place >= through {
        // More of it seen through than in place is no sight of it in place: a mug taken off a
        // table shows the table top just behind its lower points, within the tolerance.
        Sight::InPlace
    } else {
        Sight::Silent
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::segments::test_scene::{Scene, Solid};
    use zing3d_geometry::nalgebra::Point3;
    use zing3d_geometry::{PointCloud, WorldUp};

    /// Every sampled point of a node judged (nothing shared).
    fn whole(n: &ObjectNode) -> Judged {
        Judged::new(n, AbsenceConfig::default().min_points, &mut |_| false)
    }

    fn node_at(points: Vec<Point3<f32>>) -> ObjectNode {
        ObjectNode::from_cloud("thing", PointCloud::from_points(points), WorldUp::z_up()).unwrap()
    }

    /// Points on the faces of a box facing the cameras (its top and its front at `y0`), 2 cm apart.
    fn shell(min: [f32; 3], max: [f32; 3]) -> Vec<Point3<f32>> {
        let mut out = Vec::new();
        let steps = |a: f32, b: f32| (0..=((b - a) / 0.02) as usize).map(move |i| a + 0.02 * i as f32);
        for x in steps(min[0], max[0]) {
            for y in steps(min[1], max[1]) {
                out.push(Point3::new(x, y, max[2]));
            }
            for z in steps(min[2], max[2]) {
                out.push(Point3::new(x, min[1], z));
            }
        }
        out
    }

    /// A floor, a wall and a table, seen by the fixture's views.
    fn room() -> Scene {
        Scene::new(vec![
            Solid::new("floor", [-3.0, -1.0, -0.05], [3.0, 4.0, 0.0], [120, 120, 120]),
            Solid::new("wall", [-3.0, 3.0, 0.0], [3.0, 3.05, 2.5], [200, 200, 190]),
            Solid::new("table", [-1.0, 1.2, 0.0], [0.0, 1.8, 0.75], [140, 90, 40]),
        ])
    }

    #[test]
    fn a_view_sees_an_object_in_place_sees_through_where_it_was_and_is_silent_where_it_is_hidden() {
        let scene = room();
        let frames = scene.views();
        let cfg = AbsenceConfig::default();
        let sights = |n: &ObjectNode| {
            frames.iter().map(|f| sight(&whole(n), &View::new(f), &cfg, 0.02, &|_| true)).collect::<Vec<_>>()
        };
        // The table stands where it was mapped.
        let table = node_at(shell([-0.95, 1.25, 0.05], [-0.05, 1.75, 0.75]));
        assert!(sights(&table).iter().all(|s| *s == Sight::InPlace), "{:?}", sights(&table));
        // A chair mapped beside it is gone: the views see the floor and the wall through it.
        let chair = node_at(shell([0.5, 1.0, 0.0], [0.9, 1.4, 0.9]));
        assert!(sights(&chair).iter().all(|s| *s == Sight::Through), "{:?}", sights(&chair));
        // Behind the wall: hidden, no evidence either way; so is a node with no points.
        let hidden = node_at(shell([-0.5, 3.5, 0.0], [0.5, 3.9, 0.5]));
        assert!(sights(&hidden).iter().all(|s| *s == Sight::Silent), "{:?}", sights(&hidden));
        // A few points are not enough to decide.
        let few = AbsenceConfig { min_points: 100_000, ..cfg };
        assert!(
            frames
                .iter()
                .all(|f| sight(&whole(&chair), &View::new(f), &few, 0.02, &|_| true) == Sight::Silent)
        );
        assert!(AbsenceConfig::default().validate().is_ok());
        assert!(
            AbsenceConfig { max_depth_m: 0.1, ..cfg }.validate().unwrap_err().contains("absence.max_depth_m")
        );
    }

    #[test]
    fn a_view_that_sees_through_most_of_an_object_does_not_see_it_in_place() {
        // A mug's node (its points grown onto the table before it by 5 cm) whose mug was carried
        // away: the views see the table top just behind its lower points (within the tolerance) and
        // past the rest. Mostly seen through is no sight of it in place.
        let cfg = AbsenceConfig::default();
        let mut points = shell([-0.55, 1.45, 0.75], [-0.45, 1.55, 0.87]);
        points.extend(shell([-0.6, 1.4, 0.75], [-0.4, 1.44, 0.76]));
        let mug = node_at(points);
        let judge = |scene: &Scene| {
            scene
                .views()
                .iter()
                .map(|f| sight(&whole(&mug), &View::new(f), &cfg, 0.02, &|_| true))
                .collect::<Vec<_>>()
        };
        let gone = judge(&room());
        assert!(!gone.contains(&Sight::InPlace), "{gone:?}");
        // Still there, it is in place.
        let mut solids = room().solids;
        solids.push(Solid::new("mug", [-0.55, 1.45, 0.75], [-0.45, 1.55, 0.87], [30, 60, 160]));
        let there = judge(&Scene::new(solids));
        assert!(there.iter().all(|s| *s == Sight::InPlace), "{there:?}");
    }

    #[test]
    fn points_on_another_objects_surface_say_nothing_of_a_node() {
        // A chair's node grown onto the table beside it (a third of its points on the table top),
        // and the chair taken away: the views see the table top in place under those points and
        // through the rest. Judged on all of them the chair is not seen through; on its own points
        // (those off the table's surface) it is.
        let cfg = AbsenceConfig::default();
        let mut points = shell([0.05, 1.3, 0.0], [0.45, 1.7, 0.9]);
        let on_table = shell([-0.45, 1.3, 0.74], [-0.05, 1.7, 0.75]);
        points.extend(on_table.iter().copied().cycle().take(points.len() / 2));
        let chair = node_at(points);
        let on_table_top = |p: &Point3<f32>| p.x < 0.0 && (p.z - 0.75).abs() < 0.03;
        let frames = room().views();
        let judge = |shared: &mut dyn FnMut(&Point3<f32>) -> bool| {
            let judged = Judged::new(&chair, cfg.min_points, shared);
            frames.iter().map(|f| sight(&judged, &View::new(f), &cfg, 0.02, &|_| true)).collect::<Vec<_>>()
        };
        let all = judge(&mut |_| false);
        assert!(!all.contains(&Sight::Through), "{all:?}");
        // Too few points of its own to decide on: judged on all of them.
        assert_eq!(judge(&mut |_| true), all);
        let own = judge(&mut |p| on_table_top(p));
        assert!(own.iter().filter(|s| **s == Sight::Through).count() >= 2, "{own:?}");
        assert!(!own.contains(&Sight::InPlace), "{own:?}");
    }

    #[test]
    fn a_node_floating_just_before_an_unmapped_surface_is_not_seen_through() {
        // A table the map does not know (its node was grounded short of it): a node of points 20 cm in
        // front of its front face. The views see the table just behind those points.
        let scene = room();
        let frames = scene.views();
        let cfg = AbsenceConfig::default();
        let front = node_at(shell([-0.95, 0.95, 0.05], [-0.05, 1.0, 0.7]));
        let sights = |explained: &dyn Fn(&Point3<f64>) -> bool| {
            frames
                .iter()
                .map(|f| sight(&whole(&front), &View::new(f), &cfg, 0.02, explained))
                .collect::<Vec<_>>()
        };
        // What lies behind is unexplained (no structure, no object of the map), and nearer than the
        // node's size: no view sees through it.
        let unexplained = sights(&|_| false);
        assert!(!unexplained.contains(&Sight::Through), "{unexplained:?}");
        // Were the table a mapped object, the same views would see through the floating points.
        let explained = sights(&|_| true);
        assert!(explained.contains(&Sight::Through), "{explained:?}");
    }
}
