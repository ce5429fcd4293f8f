//! The engine's configuration: one struct per stage, each with defaults and a `validate()`.

use std::fmt::Display;

use serde::{Deserialize, Serialize};
use zing3d_geometry::WorldUp;
use zing3d_graph::GraphConfig;

use crate::absence::AbsenceConfig;
use crate::confirm::ConfirmConfig;
use crate::error::{MappingError, Result};
use crate::grounding::{DepthLayerConfig, GroundingKind};
use crate::lift::LiftConfig;
use crate::multiview::MultiViewConfig;
use crate::relations::RelationCheckConfig;
use crate::segments::SegmentConfig;
use crate::structure::StructureConfig;

/// When a lifted chunk object is the same physical object as one already in the graph.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct AssociationConfig {
    /// Candidates are objects whose box lies within this of the new object's box, metres.
    pub search_margin_m: f64,
    /// A point "overlaps" the other cloud when its nearest neighbour there is within this many voxels.
    pub overlap_radius_voxels: f32,
    /// At most this many points of a cloud are tested for overlap (evenly subsampled).
    pub overlap_samples: usize,
    /// Same label (similarity >= `strong_label`) needs this geometric overlap ...
    pub strong_label: f64,
    /// ... of at least this.
    pub strong_label_overlap: f64,
    /// A related label (similarity >= `weak_label`) needs more overlap ...
    pub weak_label: f64,
    /// ... of at least this.
    pub weak_label_overlap: f64,
    /// Any label with at least `min_label` similarity merges when this share of points overlap.
    pub point_overlap_alone: f64,
    /// That much point overlap merges whatever the labels, unrelated ones too: two observations on
    /// one surface are one object even when the VLM named it differently in another chunk (a remote
    /// called a phone once); the label vote then names it. Objects one frame showed side by side
    /// stay apart. Unset: on with segment grounding, whose clouds hold the object alone; off with
    /// the box-and-depth grounders, whose clouds bleed onto what an object stands on.
    pub overlap_over_labels: Option<bool>,
    /// The smallest label similarity that can merge at all.
    pub min_label: f64,
    /// The healing pass raises the overlap thresholds by this.
    pub dedupe_extra_overlap: f64,
    /// Rule 4 (adjacent part, seen so) of [`crate::association`]: on.
    pub proximity: bool,
    /// Rule 4: the boxes' gap is at most this share of the smaller object's size.
    pub relative_gap: f64,
    /// Rules 4 and 5: the share of the candidate's points that the new views see inside the new
    /// object's boxes must be at least this (where at least `seen_inside_points` of them are seen).
    pub seen_inside_min: f64,
    /// Candidate points that must be seen (inside or outside) for the share to count.
    pub seen_inside_points: usize,
    /// Rule 4 applies to objects at least this large, metres (largest box side of the smaller one): a
    /// large object (a table, a counter, a bed) is what a camera sees in parts; small ones it sees
    /// whole, and two of them hung side by side on one wall must stay two.
    pub adjacent_min_size_m: f64,
    /// Rule 5 (within uncertainty): on.
    pub uncertainty_tolerance: bool,
    /// Rule 5: the centroids are also within this many object sizes: two objects that do not overlap
    /// have centroids about a size apart or more, parts of one object less.
    pub tolerance_max_sizes: f64,
    /// Rule 5: the centroid tolerance is this many combined standard deviations ...
    pub tolerance_sigmas: f64,
    /// ... and at most this, metres.
    pub max_tolerance_m: f64,
    /// Position uncertainty of one observation at zero depth, metres (pose and box error).
    pub sigma_base_m: f64,
    /// ... plus this times depth squared (sensor noise), 1/m.
    pub sigma_depth_sq: f64,
    /// Position uncertainty of an object without recorded evidence, metres.
    pub sigma_default_m: f64,
    /// Other objects of the kind within this many object sizes (or tolerances) of the candidate make it
    /// crowded: rules 4 and 5 are off there.
    pub crowd_radius_factor: f64,
    /// Re-check nearby pairs after every chunk (healing early splits).
    pub heal: bool,
    /// Join two touching graph objects of a like label that one chunk object was accepted by, when no
    /// chunk listed them together (one box held both parts of one object).
    pub join_held_whole: bool,
    /// A new object kept apart by rule 1 from a touching candidate of its kind whose centroid is within
    /// this many sizes of its own (or inside the larger one's box) lies on the candidate's surface and
    /// is dropped as mis-grounded: two distinct objects that touch stand about a size apart.
    pub same_surface_sizes: f64,
    /// Drop such mis-grounded objects (off: keep them as nodes of their own).
    pub drop_same_surface: bool,
    /// Never merge two objects listed by one chunk, even when no frame boxed both (off: only objects
    /// one frame showed side by side are kept apart, so a VLM's failure to associate its own views
    /// can heal).
    pub whole_chunk_veto: bool,
}

impl Default for AssociationConfig {
    fn default() -> Self {
        Self {
            search_margin_m: 0.25,
            overlap_radius_voxels: 2.0,
            overlap_samples: 1500,
            strong_label: 0.8,
            strong_label_overlap: 0.3,
            weak_label: 0.4,
            weak_label_overlap: 0.55,
            point_overlap_alone: 0.75,
            overlap_over_labels: None,
            min_label: 0.15,
            dedupe_extra_overlap: 0.15,
            proximity: true,
            relative_gap: 0.25,
            seen_inside_min: 0.6,
            seen_inside_points: 20,
            adjacent_min_size_m: 0.6,
            uncertainty_tolerance: true,
            tolerance_max_sizes: 1.0,
            tolerance_sigmas: 3.0,
            max_tolerance_m: 0.5,
            sigma_base_m: 0.02,
            sigma_depth_sq: 0.006,
            sigma_default_m: 0.04,
            crowd_radius_factor: 1.5,
            heal: true,
            join_held_whole: true,
            whole_chunk_veto: false,
            same_surface_sizes: 0.5,
            drop_same_surface: true,
        }
    }
}

impl AssociationConfig {
    /// Checks ranges: label similarities and overlap thresholds are shares, `min_label <= weak_label
    /// <= strong_label`, a related label needs at least the overlap a same label does, lengths and
    /// factors are finite and not negative, sigmas positive, counts at least 1.
    ///
    /// # Errors
    /// The first value out of range, named by its path in the settings file.
    pub fn validate(&self) -> Result<(), String> {
        non_negative("association.search_margin_m", self.search_margin_m)?;
        positive("association.overlap_radius_voxels", self.overlap_radius_voxels)?;
        at_least("association.overlap_samples", self.overlap_samples, 1)?;
        share("association.strong_label", self.strong_label)?;
        share("association.strong_label_overlap", self.strong_label_overlap)?;
        share("association.weak_label", self.weak_label)?;
        share("association.weak_label_overlap", self.weak_label_overlap)?;
        share("association.point_overlap_alone", self.point_overlap_alone)?;
        share("association.min_label", self.min_label)?;
        at_most("association.min_label", self.min_label, "association.weak_label", self.weak_label)?;
        at_most("association.weak_label", self.weak_label, "association.strong_label", self.strong_label)?;
        at_most(
            "association.strong_label_overlap",
            self.strong_label_overlap,
            "association.weak_label_overlap",
            self.weak_label_overlap,
        )?;
        share("association.dedupe_extra_overlap", self.dedupe_extra_overlap)?;
        non_negative("association.relative_gap", self.relative_gap)?;
        share("association.seen_inside_min", self.seen_inside_min)?;
        at_least("association.seen_inside_points", self.seen_inside_points, 1)?;
        non_negative("association.adjacent_min_size_m", self.adjacent_min_size_m)?;
        non_negative("association.tolerance_max_sizes", self.tolerance_max_sizes)?;
        non_negative("association.tolerance_sigmas", self.tolerance_sigmas)?;
        non_negative("association.max_tolerance_m", self.max_tolerance_m)?;
        positive("association.sigma_base_m", self.sigma_base_m)?;
        non_negative("association.sigma_depth_sq", self.sigma_depth_sq)?;
        positive("association.sigma_default_m", self.sigma_default_m)?;
        non_negative("association.crowd_radius_factor", self.crowd_radius_factor)?;
        non_negative("association.same_surface_sizes", self.same_surface_sizes)?;
        Ok(())
    }
}

/// How an object's centroid is taken.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum CentroidMethod {
    /// Per chunk the support-weighted geometric median of its cloud (support: pixels times the quality
    /// of the views that saw them), combined across chunks by support: robust to the bleed of
    /// box-and-depth grounding (with it, 0.5-0.8 cm lower median error than the trimmed mean).
    ChunkMedians,
    /// The trimmed mean of the object's merged voxel cloud (each surface voxel once, the `trim`
    /// share farthest from the median left out): the paper's average of the object's points, not
    /// pulled towards the parts seen most closely. The default: segment grounding leaves little
    /// bleed, and over the quality benchmark's scenes the plain mean (`trim` 0) of its clouds is 2-4 cm
    /// closer to the truth than the chunk medians.
    #[default]
    VoxelTrimmedMean,
}

/// Centroid settings.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct CentroidConfig {
    /// Which estimate.
    pub method: CentroidMethod,
    /// The share of voxels left out by the trimmed mean.
    pub trim: f64,
}

impl Default for CentroidConfig {
    fn default() -> Self {
        Self { method: CentroidMethod::default(), trim: 0.0 }
    }
}

impl CentroidConfig {
    /// Checks ranges: `trim` in `[0, 0.9]` (the trimmed mean keeps at least a tenth of the voxels).
    ///
    /// # Errors
    /// The value out of range, named by its path in the settings file.
    pub fn validate(&self) -> Result<(), String> {
        within("centroid.trim", self.trim, 0.0, 0.9)
    }
}

/// How rooms are told apart.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct RoomConfig {
    /// A chunk or object joins a room of its type whose extent is within this, metres; farther, a new
    /// room of that type is created.
    pub join_distance_m: f64,
    /// Two rooms of one type are joined when at least this share of the smaller one's footprint lies
    /// in the other's (they have grown into each other); above 1, rooms are never joined.
    pub merge_overlap: f64,
    /// Rooms from the map: once the structure model has a floor, the rooms are the regions of its
    /// floor plan (free floor and what stands on it, parted by walls), split at doorways; the VLM's
    /// room types only name them. Off, rooms come from the VLM's room types and camera positions alone.
    pub from_map: bool,
    /// A floor cell with points between `wall_from_m` and `wall_to_m` above the floor parts rooms
    /// (a wall; tall furniture at a room's edge); the band lies above most furniture and below a
    /// door's lintel, metres.
    pub wall_from_m: f64,
    /// See `wall_from_m`, metres.
    pub wall_to_m: f64,
    /// A passage between two regions at most this wide is a doorway (they stay two rooms); wider, an
    /// opening that joins them (an open-plan space stays one room), metres.
    pub door_max_width_m: f64,
    /// A passage is a doorway only when its half width is at most this share of the half width of the
    /// narrower region's widest point (a corridor's own width is no doorway).
    pub door_share: f64,
    /// Regions whose widest points differ from the passage between them by less than this are one
    /// region (the floor's ripples, not a constriction), metres.
    pub ripple_m: f64,
    /// A region smaller than this joins the neighbour it meets across the widest passage (a closet
    /// behind a door stays part of its room; a patch of floor seen through a gap is no room), m^2.
    pub min_room_area_m2: f64,
    /// Holes in the floor plan up to this area (a pillar, a patch of floor never seen) are floor, m^2.
    pub max_hole_m2: f64,
    /// Weight of a frame's camera standing in a region, against 1 for an object in it, in the vote on
    /// the region's room type.
    pub camera_vote: f64,
}

impl Default for RoomConfig {
    fn default() -> Self {
        Self {
            join_distance_m: 1.5,
            merge_overlap: 0.5,
            from_map: true,
            wall_from_m: 1.4,
            wall_to_m: 1.9,
            door_max_width_m: 1.3,
            door_share: 0.8,
            ripple_m: 0.15,
            min_room_area_m2: 2.5,
            max_hole_m2: 0.25,
            camera_vote: 0.1,
        }
    }
}

impl RoomConfig {
    /// Checks ranges: `join_distance_m >= 0`, `merge_overlap > 0` (above 1: never join),
    /// `door_max_width_m > 0`, `door_share` in `[0, 1]`, the rest `>= 0`, all finite.
    ///
    /// # Errors
    /// The first value out of range, named by its path in the settings file.
    pub fn validate(&self) -> Result<(), String> {
        non_negative("rooms.join_distance_m", self.join_distance_m)?;
        positive("rooms.merge_overlap", self.merge_overlap)?;
        positive("rooms.wall_from_m", self.wall_from_m)?;
        if !(self.wall_to_m.is_finite() && self.wall_to_m > self.wall_from_m) {
            return Err(format!("rooms.wall_to_m must be above rooms.wall_from_m, got {}", self.wall_to_m));
        }
        positive("rooms.door_max_width_m", self.door_max_width_m)?;
        share("rooms.door_share", self.door_share)?;
        non_negative("rooms.ripple_m", self.ripple_m)?;
        non_negative("rooms.min_room_area_m2", self.min_room_area_m2)?;
        non_negative("rooms.max_hole_m2", self.max_hole_m2)?;
        non_negative("rooms.camera_vote", self.camera_vote)
    }
}

/// The whole engine's configuration.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct MappingConfig {
    /// Which grounder turns boxes into pixels.
    pub grounding: GroundingKind,
    /// Depth-layer settings of the grounders.
    pub depth_layer: DepthLayerConfig,
    /// Segment grounding: the chunk's class-agnostic 3D segments and the boxes' vote on them.
    pub segments: SegmentConfig,
    /// Floor, ceiling and walls.
    pub structure: StructureConfig,
    /// Evidence from all of an object's views: carving, layer choice, view weights.
    pub multiview: MultiViewConfig,
    /// Back-projection and cleaning of object clouds.
    pub lift: LiftConfig,
    /// How centroids are taken.
    pub centroid: CentroidConfig,
    /// Matching new objects to the graph.
    pub association: AssociationConfig,
    /// Geometric checks of relations.
    pub relations: RelationCheckConfig,
    /// Room separation.
    pub rooms: RoomConfig,
    /// Dropping objects later chunks showed without confirming them.
    pub confirm: ConfirmConfig,
    /// Marking objects removed that later views see through (a changed scene, a second visit).
    pub absence: AbsenceConfig,
    /// Record every association decision with its evidence in the chunk reports.
    pub explain: bool,
}

impl MappingConfig {
    /// The configuration of the graph this engine builds: its object clouds at the lift's voxel size
    /// (`lift.voxel_m`, the one voxel size), over the world's `up`.
    pub fn graph_config(&self, world_up: WorldUp) -> GraphConfig {
        GraphConfig { world_up, voxel_size_m: self.lift.voxel_m, ..GraphConfig::default() }
    }
}

impl MappingConfig {
    /// Parses engine settings from TOML (the `--mapping-config` file: any subset of the keys
    /// `--print-config` shows, the rest at their defaults) and validates them.
    ///
    /// # Errors
    /// [`MappingError::Config`] with the parser's message (key, line) or the value out of range.
    pub fn from_toml_str(text: &str) -> Result<Self> {
        let cfg: Self = toml::from_str(text).map_err(|e| MappingError::Config(e.to_string()))?;
        cfg.validate()?;
        Ok(cfg)
    }

    /// Reads [`Self::from_toml_str`] from a file. This and the VLM layer's `VlmConfig::load` are the
    /// only files the engine's settings come from.
    ///
    /// # Errors
    /// [`MappingError::Io`] when the file cannot be read; [`MappingError::Document`] naming the file
    /// when its content is not valid settings.
    pub fn load(path: &std::path::Path) -> Result<Self> {
        let text = std::fs::read_to_string(path)
            .map_err(|source| MappingError::Io { path: path.to_owned(), source })?;
        Self::from_toml_str(&text).map_err(|e| match e {
            MappingError::Config(detail) => MappingError::Document { path: path.to_owned(), detail },
            other => other,
        })
    }

    /// The settings as TOML, for `--print-config` (every key, so it can be edited and read back).
    #[must_use]
    pub fn to_toml_string(&self) -> String {
        toml::to_string_pretty(self).unwrap_or_default()
    }

    /// Checks every stage's settings.
    ///
    /// # Errors
    /// [`MappingError::Config`] naming the first value out of range by its path in the settings file
    /// (`lift.voxel_m`), the range and the value.
    pub fn validate(&self) -> Result<()> {
        self.depth_layer.validate().map_err(MappingError::Config)?;
        self.lift.validate().map_err(MappingError::Config)?;
        self.segments.validate().map_err(MappingError::Config)?;
        self.structure.validate().map_err(MappingError::Config)?;
        self.multiview.validate().map_err(MappingError::Config)?;
        self.centroid.validate().map_err(MappingError::Config)?;
        self.association.validate().map_err(MappingError::Config)?;
        self.relations.validate().map_err(MappingError::Config)?;
        self.rooms.validate().map_err(MappingError::Config)?;
        self.confirm.validate().map_err(MappingError::Config)?;
        self.absence.validate().map_err(MappingError::Config)?;
        Ok(())
    }
}

// Range checks shared by the stages' `validate()`. `field` is the value's path in the settings file
// (`lift.voxel_m`); every message names it, the range and the value. NaN is outside every range.

/// `field` is a finite number > 0.
pub(crate) fn positive<T: Into<f64> + Display + Copy>(field: &str, v: T) -> Result<(), String> {
    let x: f64 = v.into();
    if x.is_finite() && x > 0.0 {
        Ok(())
    } else {
        Err(format!("{field} must be a finite number > 0, got {v}"))
    }
}

/// `field` is a finite number >= 0.
pub(crate) fn non_negative<T: Into<f64> + Display + Copy>(field: &str, v: T) -> Result<(), String> {
    let x: f64 = v.into();
    if x.is_finite() && x >= 0.0 {
        Ok(())
    } else {
        Err(format!("{field} must be a finite number >= 0, got {v}"))
    }
}

/// `field` is a share, in `[0, 1]`.
pub(crate) fn share<T: Into<f64> + Display + Copy>(field: &str, v: T) -> Result<(), String> {
    let x: f64 = v.into();
    if (0.0..=1.0).contains(&x) { Ok(()) } else { Err(format!("{field} must be in [0, 1], got {v}")) }
}

/// `field` is in `[lo, hi]`.
pub(crate) fn within<T: PartialOrd + Display>(field: &str, v: T, lo: T, hi: T) -> Result<(), String> {
    if lo <= v && v <= hi { Ok(()) } else { Err(format!("{field} must be in [{lo}, {hi}], got {v}")) }
}

/// `field` is in `[lo, hi)`.
pub(crate) fn within_below<T: PartialOrd + Display>(field: &str, v: T, lo: T, hi: T) -> Result<(), String> {
    if lo <= v && v < hi { Ok(()) } else { Err(format!("{field} must be in [{lo}, {hi}), got {v}")) }
}

/// A count `field` is at least `min`.
pub(crate) fn at_least<T: PartialOrd + Display>(field: &str, v: T, min: T) -> Result<(), String> {
    if v >= min { Ok(()) } else { Err(format!("{field} must be >= {min}, got {v}")) }
}

/// `field` is at most `bound_field` (the upper of a pair).
pub(crate) fn at_most<T: PartialOrd + Display>(
    field: &str,
    v: T,
    bound_field: &str,
    bound: T,
) -> Result<(), String> {
    if v <= bound { Ok(()) } else { Err(format!("{field} must be <= {bound_field} ({bound}), got {v}")) }
}

/// `field` is above `bound_field` (the lower of a pair).
pub(crate) fn above<T: PartialOrd + Display>(
    field: &str,
    v: T,
    bound_field: &str,
    bound: T,
) -> Result<(), String> {
    if v > bound { Ok(()) } else { Err(format!("{field} must be > {bound_field} ({bound}), got {v}")) }
}

/// A field's path and a change that puts it out of range.
#[cfg(test)]
pub(crate) type BadValue<'a, C> = (&'a str, &'a dyn Fn(&mut C));

/// Test support for the stages' `validate()`: the default passes, and each case (a field's path and a
/// change that puts the field out of range) is refused with a message naming the path and the value.
#[cfg(test)]
pub(crate) fn assert_refuses<C: Default>(
    validate: impl Fn(&C) -> Result<(), String>,
    cases: &[BadValue<'_, C>],
) {
    if let Err(e) = validate(&C::default()) {
        panic!("the default is refused: {e}");
    }
    for (field, set) in cases {
        let mut bad = C::default();
        set(&mut bad);
        match validate(&bad) {
            Ok(()) => panic!("{field}: a bad value is accepted"),
            Err(e) => {
                assert!(e.starts_with(&format!("{field} must be ")) && e.contains(", got "), "{field}: {e}")
            }
        }
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;

    #[test]
    fn the_defaults_validate() {
        MappingConfig::default().validate().unwrap();
        MappingConfig::from_toml_str(&MappingConfig::default().to_toml_string()).unwrap();
    }

    #[test]
    fn association_settings_out_of_range_are_refused_by_their_path() {
        let e = AssociationConfig { strong_label: 1.5, ..Default::default() }.validate().unwrap_err();
        assert_eq!(e, "association.strong_label must be in [0, 1], got 1.5");
        let e = AssociationConfig { weak_label: 0.9, ..Default::default() }.validate().unwrap_err();
        assert_eq!(e, "association.weak_label must be <= association.strong_label (0.8), got 0.9");
        assert_refuses(
            AssociationConfig::validate,
            &[
                ("association.strong_label", &|c| c.strong_label = f64::NAN),
                ("association.min_label", &|c| c.min_label = 0.5),
                ("association.strong_label_overlap", &|c| c.strong_label_overlap = 0.6),
                ("association.point_overlap_alone", &|c| c.point_overlap_alone = -0.1),
                ("association.overlap_samples", &|c| c.overlap_samples = 0),
                ("association.overlap_radius_voxels", &|c| c.overlap_radius_voxels = f32::NAN),
                ("association.search_margin_m", &|c| c.search_margin_m = -1.0),
                ("association.max_tolerance_m", &|c| c.max_tolerance_m = f64::INFINITY),
                ("association.sigma_base_m", &|c| c.sigma_base_m = 0.0),
                ("association.seen_inside_points", &|c| c.seen_inside_points = 0),
            ],
        );
    }

    #[test]
    fn centroid_and_room_settings_out_of_range_are_refused_by_their_path() {
        assert_refuses(
            CentroidConfig::validate,
            &[
                ("centroid.trim", &|c| c.trim = f64::NAN),
                ("centroid.trim", &|c| c.trim = 0.95),
                ("centroid.trim", &|c| c.trim = -0.1),
            ],
        );
        assert_refuses(
            RoomConfig::validate,
            &[
                ("rooms.join_distance_m", &|c| c.join_distance_m = -1.0),
                ("rooms.join_distance_m", &|c| c.join_distance_m = f64::NAN),
                ("rooms.merge_overlap", &|c| c.merge_overlap = 0.0),
                ("rooms.merge_overlap", &|c| c.merge_overlap = f64::NAN),
            ],
        );
        // Above 1 is the documented "never join".
        RoomConfig { merge_overlap: 1.01, ..Default::default() }.validate().unwrap();
    }

    #[test]
    fn a_bad_value_in_a_settings_text_is_named_by_its_path() {
        for (text, field) in [
            ("[multiview]\ncarve_ratio = nan\n", "multiview.carve_ratio"),
            ("[relations]\nnear_m = -0.5\n", "relations.near_m"),
            ("[centroid]\ntrim = 2.0\n", "centroid.trim"),
            ("[association]\nstrong_label = 1.5\n", "association.strong_label"),
            ("[depth_layer]\nmax_layers = 0\n", "depth_layer.max_layers"),
        ] {
            let e = MappingConfig::from_toml_str(text).unwrap_err();
            assert!(matches!(&e, MappingError::Config(d) if d.starts_with(field)), "{text}: {e}");
        }
    }

    /// Every engine settings file that ships in the repository (a `.toml` whose top-level keys include
    /// one of [`MappingConfig`]'s; the workspace's tool files and the fuzz tree aside) still loads.
    #[test]
    fn every_engine_settings_file_in_the_repository_validates() {
        fn toml_files(dir: &std::path::Path, out: &mut Vec<std::path::PathBuf>) {
            for entry in std::fs::read_dir(dir).unwrap() {
                let path = entry.unwrap().path();
                let name = path.file_name().unwrap().to_string_lossy().into_owned();
                if path.is_dir() {
                    if !(name.starts_with('.') || ["target", "fuzz", "node_modules"].contains(&name.as_str()))
                    {
                        toml_files(&path, out);
                    }
                } else if name.ends_with(".toml")
                    && !["Cargo.toml", "rustfmt.toml", "clippy.toml"].contains(&name.as_str())
                {
                    out.push(path);
                }
            }
        }
        let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../..");
        let engine_keys: toml::Table = toml::from_str(&MappingConfig::default().to_toml_string()).unwrap();
        let mut files = Vec::new();
        toml_files(&root, &mut files);
        for path in files {
            let text = std::fs::read_to_string(&path).unwrap();
            let Ok(table) = toml::from_str::<toml::Table>(&text) else { continue };
            if table.keys().any(|k| engine_keys.contains_key(k)) {
                MappingConfig::load(&path).unwrap();
            }
        }
    }

    #[test]
    fn settings_round_trip_through_toml_and_a_partial_file_keeps_the_defaults() {
        let mut cfg = MappingConfig { grounding: GroundingKind::Mask, ..Default::default() };
        cfg.rooms.join_distance_m = 2.5;
        assert_eq!(MappingConfig::from_toml_str(&cfg.to_toml_string()).unwrap(), cfg);
        let partial =
            MappingConfig::from_toml_str("grounding = \"instance\"\n[lift]\nvoxel_m = 0.03\n").unwrap();
        assert_eq!(partial.grounding, GroundingKind::Instance);
        assert_eq!(partial.lift.voxel_m, 0.03);
        assert_eq!(partial.association, AssociationConfig::default());
    }

    #[test]
    fn a_bad_settings_file_names_itself_and_what_is_wrong() {
        let dir = std::env::temp_dir().join(format!("zing3d-mapping-config-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let bad = dir.join("engine.toml");
        std::fs::write(&bad, "[rooms]\njoin_distance_m = -1.0\n").unwrap();
        let e = MappingConfig::load(&bad).unwrap_err().to_string();
        assert!(e.contains("engine.toml") && e.contains("join_distance_m"), "{e}");
        std::fs::write(&bad, "grounding = \"laser\"\n").unwrap();
        let e = MappingConfig::load(&bad).unwrap_err().to_string();
        assert!(e.contains("engine.toml") && e.contains("laser"), "{e}");
        let missing = MappingConfig::load(&dir.join("missing.toml")).unwrap_err();
        assert!(matches!(missing, MappingError::Io { .. }), "{missing}");
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
