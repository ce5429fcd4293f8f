//! Exact ground truth of a scene (`truth.json`, format `zing3d-scene-truth` v1).
//!
//! Written by the synthetic-scene generator (`zing3d synth`) and read by the evaluation
//! ([`crate::evaluate_truth`]). World frame, metres, the up axis in [`SceneTruth::world_up`].
//!
//! Object ids are the instance ids of the dataset's instance images (0 = no object: walls, floors,
//! ceilings, background). Room ids are their own numbering.
//!
//! Room outlines ([`TruthRoom::polygon`], [`TruthRoom::floor`]), [`SceneTruth::doorways`],
//! [`SceneTruth::floors`] and [`SceneTruth::stairs`] were added within version 1: each has a serde
//! default, so a file written before them still loads (no outline: the room's extent stands for it;
//! no floors: one storey; no stairs: none). A file with no stairs does not write the key.

use std::path::Path;

use nalgebra::{Point3, Rotation3, Vector3};
use serde::{Deserialize, Serialize};
use zing3d_geometry::{Aabb, GravityBox, WorldUp};

use crate::error::{EvalError, Result};

/// Format name of `truth.json`.
pub const SCENE_TRUTH_FORMAT: &str = "zing3d-scene-truth";
/// Format version of `truth.json`.
pub const SCENE_TRUTH_VERSION: u32 = 1;

/// The gap between two axis-aligned boxes given as (min, max) corners, metres (0 where they touch or
/// overlap).
#[must_use]
pub fn box_gap_m(a: (&[f64; 3], &[f64; 3]), b: (&[f64; 3], &[f64; 3])) -> f64 {
    (0..3).map(|k| (a.0[k] - b.1[k]).max(b.0[k] - a.1[k]).max(0.0)).map(|d| d * d).sum::<f64>().sqrt()
}

/// A box turned about the up axis: centre, half extents along its own axes, and yaw.
///
/// The box's local x and y axes are the world's horizontal axes turned by `yaw_rad` about up;
/// its local z is up. For a z-up world that is `R_z(yaw)`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct TruthBox {
    /// Centre, world frame, metres.
    pub centre: [f64; 3],
    /// Half extents along the box's local x, y and up axes, metres.
    pub half_extents: [f64; 3],
    /// Rotation about the up axis, radians.
    pub yaw_rad: f64,
}

impl TruthBox {
    /// Centre as a point, world frame, metres.
    #[must_use]
    pub fn centre_point(&self) -> Point3<f64> {
        Point3::from(self.centre)
    }

    /// Volume, cubic metres.
    #[must_use]
    pub fn volume_m3(&self) -> f64 {
        self.half_extents.iter().map(|h| 2.0 * h.max(0.0)).product()
    }

    /// The same box as the geometry crate's upright box. The yaw is measured in the gravity frame of
    /// `up` ([`WorldUp::gravity_from_world`]), which is the world frame itself for a z-up world.
    #[must_use]
    pub fn to_gravity_box(&self, up: WorldUp) -> GravityBox {
        GravityBox {
            center: self.centre_point(),
            half_extents: Vector3::from(self.half_extents),
            yaw_rad: self.yaw_rad,
            up,
        }
    }

    /// The eight corners in world coordinates (bottom four, then top four).
    #[must_use]
    pub fn corners(&self, up: WorldUp) -> [Point3<f64>; 8] {
        self.to_gravity_box(up).corners()
    }

    /// The tightest axis-aligned box around the corners, world frame.
    #[must_use]
    pub fn to_aabb(&self, up: WorldUp) -> Aabb {
        self.to_gravity_box(up).to_aabb()
    }

    /// A world point in the box's own frame: origin at the centre, axes the box's local x, y and up.
    /// `gravity_from_world` is [`WorldUp::gravity_from_world`] of the scene (passed in so that loops
    /// over many points compute it once).
    #[must_use]
    pub fn point_in_box(
        &self,
        point_in_world: &Point3<f64>,
        gravity_from_world: &Rotation3<f64>,
    ) -> Vector3<f64> {
        let q = gravity_from_world * (point_in_world - self.centre_point());
        let (s, c) = self.yaw_rad.sin_cos();
        Vector3::new(c * q.x + s * q.y, -s * q.x + c * q.y, q.z)
    }

    /// Distance from a point given in the box's frame ([`Self::point_in_box`]) to the box (0 inside),
    /// metres.
    #[must_use]
    pub fn distance_from_local(&self, point_in_box: &Vector3<f64>) -> f64 {
        Vector3::from_fn(|a, _| (point_in_box[a].abs() - self.half_extents[a]).max(0.0)).norm()
    }

    /// Distance from a world point to the box (0 inside), metres.
    #[must_use]
    pub fn distance_to_point(&self, point_in_world: &Point3<f64>, up: WorldUp) -> f64 {
        self.distance_from_local(&self.point_in_box(point_in_world, &up.gravity_from_world()))
    }

    /// Whether a world point lies inside the box grown by `margin_m` along each of its own axes
    /// (faces included).
    #[must_use]
    pub fn contains_point(&self, point_in_world: &Point3<f64>, up: WorldUp, margin_m: f64) -> bool {
        let local = self.point_in_box(point_in_world, &up.gravity_from_world());
        (0..3).all(|a| local[a].abs() <= self.half_extents[a] + margin_m)
    }
}

/// One physical object.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TruthObject {
    /// Instance id in the instance images (>= 1).
    pub id: u32,
    /// Canonical label (`"dining chair"`).
    pub label: String,
    /// Other names a person or a VLM would use for it (`"chair"`, `"wooden chair"`).
    pub synonyms: Vec<String>,
    /// One of the VLM categories (furniture, appliance, electronics, ...).
    pub category: String,
    /// Colour name (`"red"`), as a description would say it.
    pub colour: String,
    /// Room id ([`TruthRoom::id`]).
    pub room: u32,
    /// The object's oriented box (tight around all of its parts).
    pub obb: TruthBox,
    /// Axis-aligned box, world frame: minimum corner.
    pub aabb_min: [f64; 3],
    /// Axis-aligned box, world frame: maximum corner.
    pub aabb_max: [f64; 3],
    /// Mean of the object's surface as the sequence sees it (2 cm voxels of every surface point
    /// rendered in any frame); the box centre when it is never seen.
    pub centroid: [f64; 3],
    /// The object it rests on, if any (a mug on a table).
    pub resting_on: Option<u32>,
    /// Frames in which at least one pixel shows it.
    pub frames_visible: u32,
}

impl TruthObject {
    /// The gap between this object's axis-aligned box and another's, metres (0 where they touch or
    /// overlap).
    #[must_use]
    pub fn box_gap_m(&self, other: &TruthObject) -> f64 {
        box_gap_m((&self.aabb_min, &self.aabb_max), (&other.aabb_min, &other.aabb_max))
    }

    /// Whether the sequence ever shows it.
    #[must_use]
    pub fn is_seen(&self) -> bool {
        self.frames_visible > 0
    }

    /// All names: the label first, then the synonyms.
    pub fn names(&self) -> impl Iterator<Item = &str> {
        std::iter::once(self.label.as_str()).chain(self.synonyms.iter().map(String::as_str))
    }

    /// Whether a graph label names this object: [`crate::labels_compatible`] with any of
    /// [`Self::names`] (same head noun, or the same name, after normalising).
    #[must_use]
    pub fn accepts_label(&self, label: &str) -> bool {
        self.names().any(|name| crate::labels_compatible(label, name))
    }

    /// The axis-aligned box (`aabb_min`, `aabb_max`), world frame.
    #[must_use]
    pub fn aabb(&self) -> Aabb {
        Aabb::new(Point3::from(self.aabb_min), Point3::from(self.aabb_max))
    }

    /// The surface centroid as a point, world frame, metres.
    #[must_use]
    pub fn centroid_point(&self) -> Point3<f64> {
        Point3::from(self.centroid)
    }
}

/// One room.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TruthRoom {
    /// Room id.
    pub id: u32,
    /// Room type (`"kitchen"`, `"living room"`, ...).
    pub room_type: String,
    /// Floor extent, world frame: minimum corner (floor height in the up coordinate).
    pub extent_min: [f64; 3],
    /// Extent: maximum corner (ceiling height in the up coordinate).
    pub extent_max: [f64; 3],
    /// Rooms joined to this one by a door.
    pub adjacent: Vec<u32>,
    /// The floor outline, world frame, metres, at floor height, counter-clockwise seen from above
    /// (from the tip of `world_up`), no repeated first point. Empty in files written before outlines:
    /// the rectangle of the extent across up stands for it then ([`Self::extent`]).
    #[serde(default)]
    pub polygon: Vec<[f64; 3]>,
    /// Storey index ([`TruthFloor::index`]); 0 in files written before storeys.
    #[serde(default)]
    pub floor: u32,
}

impl TruthRoom {
    /// The extent (`extent_min`, `extent_max`) as a box, world frame.
    #[must_use]
    pub fn extent(&self) -> Aabb {
        Aabb::new(Point3::from(self.extent_min), Point3::from(self.extent_max))
    }

    /// The outline's points, world frame, metres (empty when the file has no outline).
    pub fn polygon_points(&self) -> impl Iterator<Item = Point3<f64>> + '_ {
        self.polygon.iter().map(|p| Point3::from(*p))
    }
}

/// A doorway: an opening in the wall between two rooms.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct TruthDoorway {
    /// Centre of the opening at floor height, world frame, metres.
    pub position: [f64; 3],
    /// Width of the opening, metres.
    pub width_m: f64,
    /// The two rooms it joins ([`TruthRoom::id`]), smaller id first.
    pub rooms: [u32; 2],
    /// An open-plan opening rather than a door: the wall between the two rooms is (nearly) gone, so
    /// they are one space that may be read as one room or as two (`docs/eval.md`). Absent (false) in
    /// files written before open plans.
    #[serde(default, skip_serializing_if = "std::ops::Not::not")]
    pub open: bool,
}

impl TruthDoorway {
    /// The centre as a point, world frame, metres.
    #[must_use]
    pub fn position_point(&self) -> Point3<f64> {
        Point3::from(self.position)
    }
}

/// A storey of the building.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct TruthFloor {
    /// Storey index, 0 for the lowest ([`TruthRoom::floor`] names it).
    pub index: u32,
    /// Height of its floor along `world_up` (the up coordinate of a point on it), metres.
    pub floor_height_m: f64,
}

/// A staircase between two storeys: a straight flight with a landing at each end.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct TruthStair {
    /// The storey at its bottom ([`TruthFloor::index`]).
    pub lower_floor: u32,
    /// The storey at its top.
    pub upper_floor: u32,
    /// Centre of the bottom landing at its floor height, world frame, metres.
    pub bottom: [f64; 3],
    /// Centre of the top landing at its floor height, world frame, metres.
    pub top: [f64; 3],
    /// Clear width of the flight, metres.
    pub width_m: f64,
}

impl TruthStair {
    /// The bottom landing's centre as a point, world frame, metres.
    #[must_use]
    pub fn bottom_point(&self) -> Point3<f64> {
        Point3::from(self.bottom)
    }

    /// The top landing's centre as a point, world frame, metres.
    #[must_use]
    pub fn top_point(&self) -> Point3<f64> {
        Point3::from(self.top)
    }
}

/// A relation that holds in the scene's geometry, with a canonical predicate ("on top of",
/// "next to", ...). Only viewpoint-free predicates are listed.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct TruthRelation {
    /// Subject object id.
    pub subject: u32,
    /// Canonical predicate.
    pub predicate: String,
    /// Object id.
    pub object: u32,
}

/// What happened to an object between two visits of a scene (`zing3d synth --revisit`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum TruthChangeKind {
    /// The object stands elsewhere now (pushed across the room, carried to another table).
    Moved,
    /// The object is gone.
    Removed,
    /// The object is new.
    Added,
}

/// One change between the previous visit and this one.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TruthChange {
    /// What happened.
    pub change: TruthChangeKind,
    /// The object's id (the same in both visits' truths; a removed object's is in the previous one's
    /// only, an added object's in this one's only).
    pub id: u32,
    /// Its canonical label.
    pub label: String,
    /// Centre of its box before, world frame, metres (moved and removed).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub from: Option<[f64; 3]>,
    /// Centre of its box now (moved and added).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub to: Option<[f64; 3]>,
}

/// The whole truth of a scene.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SceneTruth {
    /// [`SCENE_TRUTH_FORMAT`].
    pub format: String,
    /// [`SCENE_TRUTH_VERSION`].
    pub version: u32,
    /// Seed the scene was generated from.
    pub seed: u64,
    /// Up axis of the world frame (unit vector).
    pub world_up: [f64; 3],
    /// Rooms.
    pub rooms: Vec<TruthRoom>,
    /// Objects, in id order.
    pub objects: Vec<TruthObject>,
    /// Relations that hold.
    pub relations: Vec<TruthRelation>,
    /// Doorways between rooms (empty in files written before doorways).
    #[serde(default)]
    pub doorways: Vec<TruthDoorway>,
    /// Storeys, lowest first (empty in files written before storeys: one storey when there are rooms,
    /// [`Self::num_floors`]).
    #[serde(default)]
    pub floors: Vec<TruthFloor>,
    /// Staircases between storeys (empty in a one-storey house, and in files written before stairs;
    /// not written when empty).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub stairs: Vec<TruthStair>,
    /// Which visit of the scene this truth is of, 1 for the first (absent: a single visit).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub visit: Option<u32>,
    /// What changed since the previous visit (empty for a first or single visit; not written then).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub changes: Vec<TruthChange>,
}

impl SceneTruth {
    /// Parses `truth.json` text and checks its format and version.
    ///
    /// # Errors
    /// [`EvalError::Json`] for bad JSON; [`EvalError::InvalidTruth`] for another format or version,
    /// or an object naming a room that does not exist.
    pub fn from_json_str(text: &str) -> Result<Self> {
        let truth: Self = serde_json::from_str(text)
            .map_err(|source| EvalError::Json { path: "<string>".into(), source })?;
        truth.validate()?;
        Ok(truth)
    }

    /// Loads and checks `truth.json`.
    ///
    /// # Errors
    /// As [`Self::from_json_str`], plus [`EvalError::Io`]; errors name the file.
    pub fn load(path: &Path) -> Result<Self> {
        let text =
            std::fs::read_to_string(path).map_err(|source| EvalError::Io { path: path.into(), source })?;
        let truth: Self =
            serde_json::from_str(&text).map_err(|source| EvalError::Json { path: path.into(), source })?;
        truth.validate().map_err(|e| match e {
            EvalError::InvalidTruth(m) => EvalError::InvalidTruth(format!("{}: {m}", path.display())),
            other => other,
        })?;
        Ok(truth)
    }

    /// The JSON text (pretty).
    ///
    /// # Errors
    /// [`EvalError::Json`] (non-finite numbers cannot be written).
    pub fn to_json_string(&self) -> Result<String> {
        serde_json::to_string_pretty(self)
            .map_err(|source| EvalError::Json { path: "<string>".into(), source })
    }

    /// Checks the header, the references between objects, rooms, doorways, storeys and stairs, the
    /// room outlines (none, or at least three finite points) and the stairs (between two distinct
    /// listed storeys, finite, of positive width).
    ///
    /// # Errors
    /// [`EvalError::InvalidTruth`].
    pub fn validate(&self) -> Result<()> {
        if self.format != SCENE_TRUTH_FORMAT {
            return Err(EvalError::InvalidTruth(format!(
                "format {:?}, expected {SCENE_TRUTH_FORMAT:?}",
                self.format
            )));
        }
        if self.version != SCENE_TRUTH_VERSION {
            return Err(EvalError::InvalidTruth(format!(
                "version {}, this build reads {SCENE_TRUTH_VERSION}",
                self.version
            )));
        }
        for o in &self.objects {
            if o.id == 0 {
                return Err(EvalError::InvalidTruth("object id 0 is reserved for background".into()));
            }
            if !self.rooms.iter().any(|r| r.id == o.room) {
                return Err(EvalError::InvalidTruth(format!(
                    "object {} names unknown room {}",
                    o.id, o.room
                )));
            }
        }
        for r in &self.relations {
            if self.object(r.subject).is_none() || self.object(r.object).is_none() {
                return Err(EvalError::InvalidTruth(format!(
                    "relation {} {:?} {} names an unknown object",
                    r.subject, r.predicate, r.object
                )));
            }
        }
        for r in &self.rooms {
            if !r.polygon.is_empty() && r.polygon.len() < 3 {
                return Err(EvalError::InvalidTruth(format!(
                    "room {} has an outline of {} points (at least 3, or none)",
                    r.id,
                    r.polygon.len()
                )));
            }
            if r.polygon.iter().flatten().any(|v| !v.is_finite()) {
                return Err(EvalError::InvalidTruth(format!("room {} has a non-finite outline", r.id)));
            }
            if !self.floors.is_empty() && !self.floors.iter().any(|f| f.index == r.floor) {
                return Err(EvalError::InvalidTruth(format!(
                    "room {} names unknown floor {}",
                    r.id, r.floor
                )));
            }
        }
        for (i, f) in self.floors.iter().enumerate() {
            if self.floors[..i].iter().any(|g| g.index == f.index) {
                return Err(EvalError::InvalidTruth(format!("floor {} is listed twice", f.index)));
            }
        }
        for d in &self.doorways {
            let [a, b] = d.rooms;
            if a == b || self.room(a).is_none() || self.room(b).is_none() {
                return Err(EvalError::InvalidTruth(format!(
                    "doorway at {:?} joins rooms {a} and {b}: two distinct known rooms expected",
                    d.position
                )));
            }
            if d.position.iter().any(|v| !v.is_finite()) {
                return Err(EvalError::InvalidTruth(format!(
                    "doorway between rooms {a} and {b} is not finite"
                )));
            }
        }
        for (i, s) in self.stairs.iter().enumerate() {
            for f in [s.lower_floor, s.upper_floor] {
                if !self.floors.iter().any(|g| g.index == f) {
                    return Err(EvalError::InvalidTruth(format!("stair {i} names unknown floor {f}")));
                }
            }
            if s.lower_floor == s.upper_floor {
                return Err(EvalError::InvalidTruth(format!(
                    "stair {i} joins floor {} to itself",
                    s.lower_floor
                )));
            }
            if s.bottom.iter().chain(&s.top).any(|v| !v.is_finite()) {
                return Err(EvalError::InvalidTruth(format!("stair {i} is not finite")));
            }
            if !(s.width_m.is_finite() && s.width_m > 0.0) {
                return Err(EvalError::InvalidTruth(format!("stair {i} has width {} m", s.width_m)));
            }
        }
        Ok(())
    }

    /// Storeys of the building: the length of [`Self::floors`], or 1 when the file lists none but has
    /// rooms (files written before storeys), else 0.
    #[must_use]
    pub fn num_floors(&self) -> usize {
        if self.floors.is_empty() { usize::from(!self.rooms.is_empty()) } else { self.floors.len() }
    }

    /// The object with this id.
    #[must_use]
    pub fn object(&self, id: u32) -> Option<&TruthObject> {
        self.objects.iter().find(|o| o.id == id)
    }

    /// The room with this id.
    #[must_use]
    pub fn room(&self, id: u32) -> Option<&TruthRoom> {
        self.rooms.iter().find(|r| r.id == id)
    }

    /// The up axis as a [`WorldUp`]; +Z when `world_up` is zero or not finite.
    #[must_use]
    pub fn up(&self) -> WorldUp {
        WorldUp::from_up(Vector3::from(self.world_up)).unwrap_or_default()
    }

    /// Objects the sequence shows at least once ([`TruthObject::is_seen`]), in id order.
    pub fn seen_objects(&self) -> impl Iterator<Item = &TruthObject> {
        self.objects.iter().filter(|o| o.is_seen())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::fixtures::{object, truth_of};

    #[test]
    fn yawed_boxes_and_other_up_axes() {
        // A 1 m x 0.2 m bench turned 90 degrees: it extends along y.
        let mut bench = object(1, "bench", &[], [0.0, 0.0, 0.25], [0.5, 0.1, 0.25]);
        bench.obb.yaw_rad = std::f64::consts::FRAC_PI_2;
        let up = WorldUp::z_up();
        assert!(bench.obb.contains_point(&Point3::new(0.0, 0.45, 0.25), up, 0.0));
        assert!(!bench.obb.contains_point(&Point3::new(0.45, 0.0, 0.25), up, 0.0));
        assert!(bench.obb.contains_point(&Point3::new(0.13, 0.0, 0.25), up, 0.05));
        assert!((bench.obb.distance_to_point(&Point3::new(0.3, 0.0, 0.25), up) - 0.2).abs() < 1e-9);
        assert!((bench.obb.volume_m3() - 0.1).abs() < 1e-12);
        let b = bench.obb.to_aabb(up);
        assert!((b.max.y - 0.5).abs() < 1e-9 && (b.max.x - 0.1).abs() < 1e-9);
        // The same scene in a y-up world: a box whose up half extent runs along world y.
        let mut truth = truth_of(vec![object(1, "crate", &[], [1.0, 0.3, 2.0], [0.2, 0.1, 0.3])], &[]);
        truth.world_up = [0.0, 1.0, 0.0];
        let yup = truth.up();
        let probe = |p: [f64; 3]| truth.objects[0].obb.contains_point(&Point3::from(p), yup, 0.0);
        assert!(probe([1.0, 0.55, 2.0]), "0.25 up of the centre is inside (half extent up is 0.3)");
        assert!(!probe([1.0, 0.3, 2.25]), "0.25 along world z is outside");
    }

    /// A truth file written before room outlines, doorways and storeys (version 1 as first released).
    const OLD_TRUTH: &str = r#"{"format": "zing3d-scene-truth", "version": 1, "seed": 3, "world_up": [0, 0, 1],
        "rooms": [{"id": 1, "room_type": "kitchen", "extent_min": [0, 0, 0], "extent_max": [4, 3, 2.5],
                   "adjacent": [2]},
                  {"id": 2, "room_type": "hallway", "extent_min": [4, 0, 0], "extent_max": [6, 3, 2.5],
                   "adjacent": [1]}],
        "objects": [], "relations": []}"#;

    #[test]
    fn old_truth_loads_and_new_keys_round_trip() {
        let old = SceneTruth::from_json_str(OLD_TRUTH).expect("a file without the new keys loads");
        assert!(old.doorways.is_empty() && old.floors.is_empty() && old.stairs.is_empty());
        assert!(old.rooms.iter().all(|r| r.polygon.is_empty() && r.floor == 0));
        assert_eq!(old.num_floors(), 1, "rooms but no storeys listed: one storey");
        assert_eq!(old.rooms[0].extent().max, Point3::new(4.0, 3.0, 2.5));

        let mut new = old.clone();
        new.rooms[0].polygon = vec![[0.0, 0.0, 0.0], [4.0, 0.0, 0.0], [4.0, 3.0, 0.0], [0.0, 3.0, 0.0]];
        new.doorways =
            vec![TruthDoorway { position: [4.0, 1.5, 0.0], width_m: 0.9, rooms: [1, 2], open: false }];
        new.floors = vec![TruthFloor { index: 0, floor_height_m: 0.0 }];
        let text = new.to_json_string().expect("finite");
        assert!(!text.contains("\"stairs\""), "no stairs, no key: {text}");
        for key in ["\"polygon\"", "\"floor\": 0", "\"doorways\"", "\"width_m\": 0.9", "\"floor_height_m\""] {
            assert!(text.contains(key), "{key} missing from {text}");
        }
        let back = SceneTruth::from_json_str(&text).expect("round trip");
        assert_eq!(back, new);
        assert_eq!(back.doorways[0].position_point(), Point3::new(4.0, 1.5, 0.0));
        assert_eq!(back.num_floors(), 1);
        assert_eq!(SceneTruth { rooms: Vec::new(), ..old.clone() }.num_floors(), 0);
    }

    #[test]
    fn bad_outlines_doorways_and_floors_are_refused() {
        let old = SceneTruth::from_json_str(OLD_TRUTH).expect("valid");
        let refused = |t: &SceneTruth, what: &str| {
            let e = t.validate().expect_err(what).to_string();
            assert!(e.contains(what), "{e} lacks {what}");
        };
        let mut t = old.clone();
        t.rooms[0].polygon = vec![[0.0; 3], [1.0, 0.0, 0.0]];
        refused(&t, "outline of 2 points");
        t.rooms[0].polygon = vec![[0.0; 3], [1.0, 0.0, 0.0], [f64::NAN, 1.0, 0.0]];
        refused(&t, "non-finite outline");
        let mut t = old.clone();
        t.doorways =
            vec![TruthDoorway { position: [4.0, 1.5, 0.0], width_m: 0.9, rooms: [1, 3], open: false }];
        refused(&t, "joins rooms 1 and 3");
        t.doorways[0].rooms = [2, 2];
        refused(&t, "joins rooms 2 and 2");
        let mut t = old.clone();
        t.floors = vec![TruthFloor { index: 1, floor_height_m: 3.0 }];
        refused(&t, "names unknown floor 0");
        t.floors = vec![TruthFloor { index: 0, floor_height_m: 0.0 }; 2];
        refused(&t, "floor 0 is listed twice");
        let (mut t, _) = two_storeys();
        t.stairs[0].upper_floor = 2;
        refused(&t, "stair 0 names unknown floor 2");
        t.stairs[0].upper_floor = 0;
        refused(&t, "stair 0 joins floor 0 to itself");
        t.stairs[0].upper_floor = 1;
        t.stairs[0].top[2] = f64::INFINITY;
        refused(&t, "stair 0 is not finite");
        t.stairs[0].top[2] = 2.8;
        t.stairs[0].width_m = 0.0;
        refused(&t, "stair 0 has width 0 m");
        t.stairs[0].width_m = 1.0;
        t.floors.pop();
        refused(&t, "names unknown floor 1");
    }

    /// The old file's two rooms on two storeys, joined by a stair; and its JSON text.
    fn two_storeys() -> (SceneTruth, String) {
        let mut t = SceneTruth::from_json_str(OLD_TRUTH).expect("valid");
        t.floors =
            vec![TruthFloor { index: 0, floor_height_m: 0.0 }, TruthFloor { index: 1, floor_height_m: 2.8 }];
        t.rooms[1].floor = 1;
        t.rooms[1].extent_min[2] = 2.8;
        t.rooms[1].extent_max[2] = 5.4;
        t.rooms[1].polygon = vec![[4.0, 0.0, 2.8], [6.0, 0.0, 2.8], [6.0, 3.0, 2.8], [4.0, 3.0, 2.8]];
        t.stairs = vec![TruthStair {
            lower_floor: 0,
            upper_floor: 1,
            bottom: [0.5, -0.55, 0.0],
            top: [5.42, -0.55, 2.8],
            width_m: 1.0,
        }];
        let text = t.to_json_string().expect("finite");
        (t, text)
    }

    #[test]
    fn a_two_storey_truth_with_a_stair_round_trips() {
        let (t, text) = two_storeys();
        for key in ["\"stairs\"", "\"lower_floor\": 0", "\"upper_floor\": 1", "\"floor\": 1"] {
            assert!(text.contains(key), "{key} missing from {text}");
        }
        let back = SceneTruth::from_json_str(&text).expect("round trip");
        assert_eq!(back, t);
        assert_eq!(back.num_floors(), 2);
        assert_eq!(back.stairs[0].top_point(), Point3::new(5.42, -0.55, 2.8));
        assert_eq!(back.stairs[0].bottom_point().z, 0.0);
    }
}
