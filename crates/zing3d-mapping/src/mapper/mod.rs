//! The incremental engine: one call per chunk, reading like the method.
//!
//! ```text
//! process_chunk(chunk 2D graph, chunk frames):
//!   room      <- the chunk's room type, told apart from other rooms of that type by where the camera is
//!   structure <- floor, ceiling and walls, updated with the chunk's frames
//!   segments  <- the chunk's frames fused and cut into class-agnostic 3D segments; the objects' boxes
//!                vote on them (ungrounded and outvoted objects are dropped here)
//!   for each chunk object:
//!     ground  <- its segments' pixels in its views (or, with box-depth grounding, per view the
//!                candidate depth layer the object's other views agree with)
//!     lift    <- back-project, drop structural points, (box-depth: carve with the other views' boxes),
//!                cluster
//!     match   <- the graph object the evidence says it is (association rules), if any
//!     merge into the match, or insert as a new object; hang it under its room
//!   relate    <- the chunk's relations between the global objects
//!   heal      <- re-check nearby pairs as their geometry improved; merge the ones now clearly one
//!   check     <- distances and geometric checks of the touched relations
//!   rooms     <- refresh room extents
//! ```

mod evidence;
mod heal;
mod revisit;

use std::collections::{BTreeMap, BTreeSet};

use zing3d_geometry::nalgebra::Point3;
use zing3d_geometry::{Frame, PointCloud, Pose, WorldUp};
use zing3d_graph::{CheckStatus, ObjectId, SceneGraph};
use zing3d_scene2d::{ChunkGraph, ChunkObject, PredicateKind, normalize_predicate, normalize_room_type};

use crate::association::{Associator, Rule};
use crate::config::{CentroidMethod, MappingConfig};
use crate::error::{MappingError, Result};
use crate::grounding::{Grounder, Grounding, GroundingKind, grounder, in_depth_pixels};
use crate::lift::{LiftedObject, ObjectLifter};
use crate::multiview::ObjectViews;
use crate::relations::check_predicate;
use crate::report::{
    AssociationRecord, CentroidEvidence, ChunkReport, MAPPER_STATE_FORMAT, MAPPER_STATE_VERSION, MapperState,
    ObjectPreview, Outcome, Stage, timed,
};
use crate::rooms::Rooms;
use crate::rooms::layout::{CameraVote, Laid, lay_out_rooms};
use crate::rooms::storeys::{floor_layer, storey_plans};
use crate::segments::ChunkSegments;
use crate::segments::votes::{Claim, Claims, vote};
use crate::structure::Structure;
use zing3d_vocab::{HeadNounSimilarity, LabelSimilarity};

/// The working set of one chunk: which graph objects it touched, what its objects became, which
/// relations it stated.
#[derive(Debug, Default)]
struct ChunkWork {
    touched: BTreeSet<ObjectId>,
    assigned: BTreeMap<u32, ObjectId>,
    stated: BTreeSet<(ObjectId, ObjectId, String)>,
    /// (object, part): a chunk object merged into the first held the second whole in its boxes
    /// ([`Mapper::held_whole`]); joined at the start of healing.
    held_whole: Vec<(ObjectId, ObjectId)>,
}

impl ChunkWork {
    /// `gone` was merged into `keep`.
    fn absorbed(&mut self, keep: ObjectId, gone: ObjectId) {
        self.touched.remove(&gone);
        self.touched.insert(keep);
        for (a, b) in &mut self.held_whole {
            for x in [a, b] {
                if *x == gone {
                    *x = keep;
                }
            }
        }
        for v in self.assigned.values_mut() {
            if *v == gone {
                *v = keep;
            }
        }
        self.stated = std::mem::take(&mut self.stated)
            .into_iter()
            .filter_map(|(a, b, p)| {
                let a = if a == gone { keep } else { a };
                let b = if b == gone { keep } else { b };
                (a != b).then_some((a, b, p))
            })
            .collect();
    }
}

/// Where association put a lifted chunk object.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Placed {
    /// Merged into this graph object.
    Merged(ObjectId),
    /// Inserted as this new graph object.
    New(ObjectId),
    /// Dropped as mis-grounded, by this rule ([`Rule::mis_grounds`]).
    Dropped(Rule),
}

/// The incremental 3D scene-graph engine.
pub struct Mapper {
    graph: SceneGraph,
    config: MappingConfig,
    state: MapperState,
    structure: Structure,
    grounder: Box<dyn Grounder>,
    similarity: Box<dyn LabelSimilarity>,
}

impl std::fmt::Debug for Mapper {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Mapper")
            .field("objects", &self.graph.num_objects())
            .field("rooms", &self.graph.num_rooms())
            .field("grounder", &self.grounder.name())
            .field("floor_m", &self.structure.floor_m())
            .field("chunks_done", &self.state.chunks_done.len())
            .finish()
    }
}

impl Mapper {
    /// An engine over an empty graph.
    pub fn new(graph: SceneGraph, config: MappingConfig) -> Result<Self> {
        Self::resume(graph, MapperState::default(), config)
    }

    /// An engine continuing from a saved graph and state.
    pub fn resume(graph: SceneGraph, state: MapperState, config: MappingConfig) -> Result<Self> {
        config.validate()?;
        if state.format != MAPPER_STATE_FORMAT || state.version != MAPPER_STATE_VERSION {
            return Err(MappingError::Config(format!(
                "mapper state is {} v{}, expected {MAPPER_STATE_FORMAT} v{MAPPER_STATE_VERSION}",
                state.format, state.version
            )));
        }
        let graph_voxel_m = graph.config().voxel_size_m;
        if graph_voxel_m != config.lift.voxel_m {
            return Err(MappingError::Config(format!(
                "lift.voxel_m ({} m) differs from the graph's voxel_size_m ({graph_voxel_m} m): the engine's \
                 object clouds are the graph's, so both have one voxel size (MappingConfig::graph_config)",
                config.lift.voxel_m
            )));
        }
        let grounder = grounder(config.grounding, config.depth_layer);
        let structure = Structure::new(config.structure, graph.config().world_up, state.structure.clone());
        Ok(Self { graph, config, state, structure, grounder, similarity: Box::new(HeadNounSimilarity) })
    }

    /// Replaces the grounder (e.g. a model-based one).
    pub fn with_grounder(mut self, grounder: Box<dyn Grounder>) -> Self {
        self.grounder = grounder;
        self
    }

    /// Replaces the label similarity (e.g. text embeddings).
    pub fn with_similarity(mut self, similarity: Box<dyn LabelSimilarity>) -> Self {
        self.similarity = similarity;
        self
    }

    /// The graph built so far.
    pub fn graph(&self) -> &SceneGraph {
        &self.graph
    }

    /// The graph, for exports that drain its change log.
    pub fn graph_mut(&mut self) -> &mut SceneGraph {
        &mut self.graph
    }

    /// The engine's own state (for checkpoints).
    pub fn state(&self) -> &MapperState {
        &self.state
    }

    /// The structural-surface model learned so far.
    pub fn structure(&self) -> &Structure {
        &self.structure
    }

    /// Updates the structural-surface model with frames (process_chunk does this with its frames).
    pub fn observe_structure(&mut self, frames: &[Frame]) {
        self.structure.observe(frames);
        self.state.structure = self.structure.state();
    }

    /// Grounds and lifts one chunk object as [`Mapper::process_chunk`] would, without changing the
    /// graph.
    pub fn preview_object(&self, object: &ChunkObject, frames: &[Frame]) -> Result<ObjectPreview> {
        let object = &in_depth_pixels(object, frames);
        let views = ObjectViews::new(object, frames, self.config.multiview);
        let mut warnings = Vec::new();
        let groundings = if self.config.grounding == GroundingKind::Segments {
            let segments = self.segment(frames);
            let claims = vote(&segments, &[object], &self.config.segments);
            self.segment_groundings(&segments, &claims, 0, object, frames)
        } else {
            self.ground(object, frames, &views, &mut warnings)
        };
        let lifted = if groundings.is_empty() {
            None
        } else {
            self.lifter().lift(object, 0, frames, &groundings, &views, &mut warnings)?
        };
        let sigma_default = self.config.association.sigma_default_m;
        Ok(ObjectPreview {
            centroid: lifted
                .as_ref()
                .and_then(|l| self.centroid_estimate(l.node.cloud(), l.evidence.as_ref())),
            structural_voxels: lifted.as_ref().map_or(0, |l| l.structural),
            carved_voxels: lifted.as_ref().map_or(0, |l| l.carved),
            sigma_m: lifted.as_ref().map_or(sigma_default, |l| l.uncertainty.sigma_m(sigma_default)),
            cloud: lifted.map(|l| l.node.cloud().clone()),
            groundings,
        })
    }

    /// The configuration.
    pub fn config(&self) -> &MappingConfig {
        &self.config
    }

    /// The association step over the current graph.
    fn associator(&self) -> Associator<'_> {
        Associator {
            graph: &self.graph,
            config: &self.config.association,
            similarity: self.similarity.as_ref(),
            uncertainty: &self.state.uncertainty,
            overlap_over_labels: self
                .config
                .association
                .overlap_over_labels
                .unwrap_or(self.config.grounding == GroundingKind::Segments),
        }
    }

    /// The lift step.
    fn lifter(&self) -> ObjectLifter<'_> {
        ObjectLifter {
            config: &self.config,
            structure: &self.structure,
            up: self.graph.config().world_up,
            voted: self.config.grounding == GroundingKind::Segments,
            visit: self.state.visit,
        }
    }

    /// The room layer of the graph.
    fn rooms(&mut self) -> Rooms<'_> {
        Rooms { graph: &mut self.graph, config: &self.config.rooms }
    }

    /// Hangs each of `objects` that is in no room under the room whose extent lies nearest its
    /// centroid (when the floor plan could not be laid out); returns how many were placed.
    fn place_in_nearest_room(&mut self, objects: &BTreeSet<ObjectId>) -> Result<usize> {
        let mut placed = 0usize;
        for &id in objects {
            let Some(o) = self.graph.object(id).filter(|o| o.room().is_none()) else { continue };
            let c = o.centroid();
            let nearest = self
                .graph
                .rooms()
                .filter_map(|(r, room)| room.extent.map(|e| (e.distance_to_point(&c), r)))
                .min_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
            if let Some((_, room)) = nearest {
                self.graph.set_object_room(id, Some(room))?;
                placed += 1;
            }
        }
        Ok(placed)
    }

    /// The rooms from the map: the structure model's floor plan cut into rooms at its doorways and
    /// made the graph's room layer; `None` (the graph unchanged) while there is no floor plan.
    fn lay_out_rooms(&mut self) -> Result<Option<Laid>> {
        let (plans, stairs) = storey_plans(&self.structure, &self.config.rooms);
        if plans.is_empty() {
            return Ok(None);
        }
        lay_out_rooms(&mut self.graph, &plans, &stairs, &self.state.room_votes, &self.config.rooms)
    }

    /// The graph's floor layer from the structure model's storeys and stairs.
    fn set_floor_layer(&mut self) -> Result<()> {
        let (floors, stairs) = floor_layer(&self.structure, self.graph.floors());
        Ok(self.graph.set_floor_layer(floors, stairs)?)
    }

    /// Consumes the engine, returning the graph.
    pub fn into_graph(self) -> SceneGraph {
        self.graph
    }

    /// Whether chunk `chunk_index` of this visit was already applied.
    pub fn is_done(&self, chunk_index: usize) -> bool {
        self.state.chunks_done.contains(&(chunk_index + self.state.chunk_offset))
    }

    /// Applies one chunk: its 2D scene graph and its frames (in the chunk's order).
    pub fn process_chunk(&mut self, chunk: &ChunkGraph, frames: &[Frame]) -> Result<ChunkReport> {
        // This visit's chunks follow the earlier visits' (see `next_visit`).
        let ci = chunk.chunk_index + self.state.chunk_offset;
        if frames.len() != chunk.frames.len() {
            return Err(MappingError::Chunk {
                chunk: ci,
                message: format!("{} frames given for a chunk of {}", frames.len(), chunk.frames.len()),
            });
        }
        let mut report = ChunkReport {
            chunk_index: chunk.chunk_index,
            objects_in: chunk.objects.len(),
            ..Default::default()
        };
        if frames.is_empty() {
            self.state.chunks_done.insert(ci);
            return Ok(report);
        }
        let mut work = ChunkWork::default();
        let tm = &mut report.timings;
        let previous_room = self.state.last_room;
        // Rooms from the map, once there is one: the chunk's room types are only votes.
        let from_map = self.config.rooms.from_map && self.state.rooms_from_map;
        let chunk_room = if from_map {
            None
        } else {
            Some(timed(&mut tm.rooms_s, || {
                self.rooms().place_chunk(&chunk.room_type, frames, previous_room)
            })?)
        };
        let chunk_room_type = normalize_room_type(&chunk.room_type);
        self.state.room_votes.cameras.extend(frames.iter().map(|f| CameraVote {
            position: f.world_from_camera.translation.vector.into(),
            room_type: chunk_room_type.clone(),
        }));
        timed(&mut tm.structure_s, || self.structure.observe(frames));
        let objects: Vec<_> = chunk.objects.iter().map(|o| in_depth_pixels(o, frames)).collect();
        let segmented = (self.config.grounding == GroundingKind::Segments).then(|| {
            let segments = timed(&mut report.timings.segments_s, || self.segment(frames));
            let claims = timed(&mut report.timings.grounding_s, || {
                let plain: Vec<&ChunkObject> = objects.iter().map(|o| o.as_ref()).collect();
                vote(&segments, &plain, &self.config.segments)
            });
            report.segments = segments.len();
            (segments, claims)
        });
        for (oi, object) in objects.iter().enumerate() {
            let object = object.as_ref();
            let views = ObjectViews::new(object, frames, self.config.multiview);
            let groundings = match &segmented {
                Some((segments, claims)) => {
                    if !Self::kept_by_vote(&claims.claims[oi], ci, object, &mut report) {
                        continue;
                    }
                    timed(&mut report.timings.grounding_s, || {
                        self.segment_groundings(segments, claims, oi, object, frames)
                    })
                }
                None => timed(&mut report.timings.grounding_s, || {
                    self.ground(object, frames, &views, &mut report.warnings)
                }),
            };
            if groundings.is_empty() {
                report.warnings.push(format!(
                    "chunk {ci} object {} ({}): no view could be grounded",
                    object.id, object.label
                ));
                continue;
            }
            let lifted = timed(&mut report.timings.lifting_s, || {
                self.lifter().lift(object, ci, frames, &groundings, &views, &mut report.warnings)
            })?;
            let Some(lifted) = lifted else { continue };
            let (placed, record, held) =
                timed(&mut report.timings.merging_s, || self.associate_and_merge(lifted, &views))?;
            report.associations.extend(record);
            let id = match placed {
                Placed::Merged(id) => {
                    report.objects_matched += 1;
                    id
                }
                Placed::New(id) => {
                    report.objects_new += 1;
                    id
                }
                Placed::Dropped(why) => {
                    let how = why.mis_grounding().unwrap_or("mis-grounded");
                    report
                        .warnings
                        .push(format!("chunk {ci} object {} ({}): {how}: dropped", object.id, object.label));
                    continue;
                }
            };
            report.objects_lifted += 1;
            work.held_whole.extend(held.into_iter().map(|part| (id, part)));
            work.assigned.insert(object.id, id);
            work.touched.insert(id);
            let own = if object.room_type.trim().is_empty() { &chunk.room_type } else { &object.room_type };
            self.state.room_votes.vote_object(id, own);
            if let Some(chunk_room) = &chunk_room {
                timed(&mut report.timings.rooms_s, || {
                    self.rooms().place_object(id, &object.room_type, &chunk.room_type, chunk_room)
                })?;
            }
        }
        report.relations_added =
            timed(&mut report.timings.relations_s, || self.relate(chunk, &mut work, &mut report.warnings))?;
        let healed = timed(&mut report.timings.merging_s, || self.heal(&mut work, &mut report.associations))?;
        report.duplicates_merged = healed;
        report.objects_unconfirmed =
            timed(&mut report.timings.merging_s, || self.confirm(ci, frames, &work, &mut report.warnings));
        let mut retired = 0usize;
        report.objects_removed = timed(&mut report.timings.merging_s, || {
            self.absence(ci, frames, &work, &mut report.warnings, &mut retired)
        });
        let (moved, added, retired_by_moves) = timed(&mut report.timings.merging_s, || {
            self.moves_and_additions(ci, frames, &mut report.warnings)
        });
        (report.objects_moved, report.objects_added) = (moved, added);
        report.relations_retired = retired + retired_by_moves;
        let viewpoint = frames[frames.len() / 2].world_from_camera;
        let up = self.graph.config().world_up;
        timed(&mut report.timings.relations_s, || {
            self.check_relations(&work.touched, &work.stated, &viewpoint, &up)
        })?;
        if let Some(chunk_room) = &chunk_room {
            let tidied = timed(&mut report.timings.rooms_s, || {
                let mut rooms = self.rooms();
                rooms.grow_with_objects(&work.touched);
                rooms.tidy(chunk_room, previous_room, &work.touched)
            })?;
            report.rooms_merged = tidied.merged;
            report.rooms_dropped = tidied.dropped;
            self.state.last_room = Some(tidied.chunk_room);
        }
        self.set_floor_layer()?;
        if self.config.rooms.from_map {
            let laid = timed(&mut report.timings.rooms_s, || self.lay_out_rooms())?;
            match laid {
                Some(laid) => {
                    self.state.rooms_from_map = true;
                    report.room_regions = laid.rooms;
                    report.doorways = laid.doorways;
                    report.rooms_dropped += laid.removed;
                }
                None if from_map => {
                    let placed = self.place_in_nearest_room(&work.touched)?;
                    report.warnings.push(format!(
                        "chunk {ci}: the floor plan gave no room region (too large, or its floor was lost); \
                         {placed} new objects hang under the nearest room, the rooms keep their regions"
                    ));
                }
                None => {}
            }
        }
        report.assignments = work.assigned.iter().map(|(k, v)| (*k, v.0)).collect();
        self.state.chunks_done.insert(ci);
        self.state.structure = self.structure.state();
        Ok(report)
    }

    /// Grounds every view of the object in the chunk: of each view's candidate layers, the one the
    /// object's other views agree with, off structural surfaces (the densest where they are silent).
    /// Returns (frame position in the chunk, grounding) per grounded view.
    fn ground(
        &self,
        object: &ChunkObject,
        frames: &[Frame],
        views: &ObjectViews<'_>,
        warnings: &mut Vec<String>,
    ) -> Vec<(usize, Grounding)> {
        let mut out = Vec::new();
        let mut vi = 0usize;
        for view in &object.views {
            let Some(frame) = frames.get(view.frame) else {
                warnings
                    .push(format!("object {}: view of frame {} outside the chunk", object.id, view.frame));
                continue;
            };
            let mut candidates = self.grounder.candidates(frame, view);
            let pick = views.choose_layer(
                vi,
                &candidates,
                |p| self.structure.is_structural(p),
                || format!("object {} ({}) frame {}", object.id, object.label, frame.name),
            );
            vi += 1;
            if pick < candidates.len() {
                out.push((view.frame, candidates.swap_remove(pick)));
            }
        }
        out
    }

    /// Whether the vote kept a chunk object; a dropped one is counted and warned about in the report.
    fn kept_by_vote(claim: &Claim, ci: usize, object: &ChunkObject, report: &mut ChunkReport) -> bool {
        let why = match claim {
            Claim::Whole(_) | Claim::Partial(_) => return true,
            Claim::Ungrounded => {
                report.objects_ungrounded += 1;
                "its boxes hold no segment of its own (only floor, wall or ceiling, or no depth): dropped as \
                 ungrounded"
            }
            Claim::Outvoted => {
                report.objects_outvoted += 1;
                "other objects won the segments its boxes hold (all of them, or all but crumbs): dropped as \
                 mis-grounded"
            }
        };
        report.warnings.push(format!("chunk {ci} object {} ({}): {why}", object.id, object.label));
        false
    }

    /// The chunk's class-agnostic segments.
    fn segment(&self, frames: &[Frame]) -> ChunkSegments {
        let lift = &self.config.lift;
        ChunkSegments::build(
            frames,
            &self.structure,
            &self.config.segments,
            (lift.min_depth_m, lift.max_depth_m),
        )
    }

    /// The groundings of chunk object `oi` from the vote.
    fn segment_groundings(
        &self,
        segments: &ChunkSegments,
        claims: &Claims,
        oi: usize,
        object: &ChunkObject,
        frames: &[Frame],
    ) -> Vec<(usize, Grounding)> {
        claims.groundings(segments, oi, object, frames, &self.config.segments, &self.config.depth_layer)
    }

    /// Finds the graph object the lifted object is, merges it there or inserts it; returns where it
    /// went ([`Placed`]: merged, new, or dropped as mis-grounded on another object's surface) and the
    /// decision's record (with [`MappingConfig::explain`]).
    fn associate_and_merge(
        &mut self,
        lifted: LiftedObject,
        views: &ObjectViews<'_>,
    ) -> Result<(Placed, Option<AssociationRecord>, Vec<ObjectId>)> {
        let sigma = lifted.uncertainty.sigma_m(self.config.association.sigma_default_m);
        let (found, candidates) = self.associator().find_match(&lifted.node, sigma, Some(views), 0.0);
        let mis_grounded = candidates.iter().find(|e| e.rule.mis_grounds()).map(|e| e.rule);
        let held = found.map(|f| self.held_whole(f, &candidates)).unwrap_or_default();
        let mut record = self.config.explain.then(|| {
            AssociationRecord {
                stage: Stage::Associate,
                chunk_object: lifted.node.sources.iter().next().map(|s| s.chunk_object),
                object: None,
                label: lifted.node.label().to_string(),
                outcome: Outcome::New,
                merged_into: found.map(|f| f.0),
                candidates: Vec::new(),
                candidates_left_out: 0,
            }
            .with_candidates(candidates)
        });
        let (placed, id) = match found {
            None if mis_grounded.is_some() && self.config.association.drop_same_surface => {
                if let Some(r) = &mut record {
                    r.outcome = Outcome::Dropped;
                }
                let why = mis_grounded.unwrap_or_default();
                return Ok((Placed::Dropped(why), record, Vec::new()));
            }
            Some(existing) => {
                let new_id = self.graph.try_insert_object(lifted.node)?;
                self.graph.merge_objects(existing, new_id)?;
                if let Some(r) = &mut record {
                    r.outcome = Outcome::Merged;
                }
                (Placed::Merged(existing), existing)
            }
            None => {
                let id = self.graph.try_insert_object(lifted.node)?;
                (Placed::New(id), id)
            }
        };
        if let Some(e) = lifted.evidence {
            self.state.centroid_evidence.entry(id).or_default().add(&e);
        }
        self.state.uncertainty.entry(id).or_default().add(&lifted.uncertainty);
        self.apply_centroid(id)?;
        Ok((placed, record, held))
    }

    /// Adds the chunk's relations between its global objects; returns how many.
    fn relate(
        &mut self,
        chunk: &ChunkGraph,
        work: &mut ChunkWork,
        warnings: &mut Vec<String>,
    ) -> Result<usize> {
        let mut added = 0usize;
        for r in &chunk.relations {
            let (Some(&s), Some(&o)) = (work.assigned.get(&r.subject), work.assigned.get(&r.object)) else {
                continue;
            };
            if s == o {
                warnings.push(format!(
                    "chunk {}: relation {} {} {} joins one merged object: dropped",
                    chunk.chunk_index, r.subject, r.predicate, r.object
                ));
                continue;
            }
            self.graph.add_relation(s, &r.predicate, o, 1)?;
            work.stated.insert((s, o, normalize_predicate(&r.predicate)));
            added += 1;
        }
        Ok(added)
    }

    /// Sets an object's centroid from its cloud or its evidence (its boxes stay as fitted to its cloud).
    fn apply_centroid(&mut self, id: ObjectId) -> Result<()> {
        let Some(o) = self.graph.object(id) else { return Ok(()) };
        let Some(c) = self.centroid_estimate(o.cloud(), self.state.centroid_evidence.get(&id)) else {
            return Ok(());
        };
        let mut geometry = *o.geometry();
        if (geometry.centroid - c).norm() > 0.0 {
            geometry.centroid = c;
            self.graph.set_object_geometry(id, geometry)?;
        }
        Ok(())
    }

    /// The centroid by the configured method, from an object's cloud or its centroid evidence.
    fn centroid_estimate(
        &self,
        cloud: &PointCloud,
        evidence: Option<&CentroidEvidence>,
    ) -> Option<Point3<f64>> {
        match self.config.centroid.method {
            CentroidMethod::VoxelTrimmedMean => {
                zing3d_geometry::trimmed_mean_centroid(&cloud.points, self.config.centroid.trim)
            }
            CentroidMethod::ChunkMedians => evidence.and_then(CentroidEvidence::centroid),
        }
    }

    /// Recomputes distances and geometric checks of the relations touching `ids`. Directional
    /// predicates are judged from `viewpoint` only when this chunk stated them.
    fn check_relations(
        &mut self,
        ids: &BTreeSet<ObjectId>,
        stated: &BTreeSet<(ObjectId, ObjectId, String)>,
        viewpoint: &Pose,
        up: &WorldUp,
    ) -> Result<()> {
        let mut keys: BTreeSet<(ObjectId, ObjectId)> = BTreeSet::new();
        for id in ids {
            if self.graph.contains_object(*id) {
                keys.extend(self.graph.relation_keys_of(*id));
            }
        }
        for (s, o) in keys {
            let (d, c) = self.graph.object_distances(s, o)?;
            self.graph.set_relation_distances(s, o, d, c)?;
            let predicates: Vec<(String, CheckStatus)> = match self.graph.relation(s, o) {
                Some(r) => r.predicates().map(|(p, sup)| (p.to_string(), sup.status)).collect(),
                None => continue,
            };
            let (Some(sn), Some(on)) = (self.graph.object(s), self.graph.object(o)) else { continue };
            let mut updates = Vec::new();
            for (p, status) in predicates {
                let directional = PredicateKind::of(&p).is_directional();
                let now_stated = stated.contains(&(s, o, p.clone()));
                if directional && !now_stated && status != CheckStatus::Unchecked {
                    continue;
                }
                let camera = (directional && now_stated).then_some(viewpoint);
                let new = check_predicate(&p, sn, on, c, up, camera, &self.config.relations);
                if new != status {
                    updates.push((p, new));
                }
            }
            for (p, st) in updates {
                self.graph.set_predicate_status(s, o, &p, st)?;
            }
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::association::ObjectUncertainty;
    use crate::test_frame::{node, seen_in, shell};

    #[test]
    fn the_engine_and_its_graph_have_one_voxel_size() {
        let mut cfg = MappingConfig::default();
        cfg.lift.voxel_m = 0.03;
        let graph = SceneGraph::new(cfg.graph_config(WorldUp::z_up())).unwrap();
        assert_eq!(graph.config().voxel_size_m, 0.03);
        assert!(Mapper::new(graph, cfg.clone()).is_ok());
        let other = SceneGraph::new(GraphConfig::default()).unwrap();
        let err = Mapper::new(other, cfg).unwrap_err().to_string();
        assert!(err.contains("lift.voxel_m") && err.contains("voxel_size_m"), "{err}");
    }
    use zing3d_graph::GraphConfig;
    use zing3d_graph::ObjectNode;
    use zing3d_scene2d::ChunkObject;

    /// The outcome recorded for `--explain` is what happened: a mis-grounded object kept because the
    /// drop is off is a new object, not "dropped".
    #[test]
    fn the_recorded_outcome_is_what_happened_to_the_object() {
        let all = [true; 5];
        let chair = seen_in(node("chair", shell([0.0, 0.0, 0.0], [0.5, 0.5, 0.9], all), 3), 30);
        // The same frame's second chair grounded on the first one's back.
        let sliver = || seen_in(node("chair", shell([0.0, 0.5, 0.5], [0.5, 0.52, 0.9], all), 3), 30);
        let again = || seen_in(node("chair", shell([0.01, 0.0, 0.0], [0.51, 0.5, 0.9], all), 4), 40);
        let object = ChunkObject {
            id: 1,
            label: "chair".into(),
            description: String::new(),
            category: "furniture".into(),
            room_type: String::new(),
            views: Vec::new(),
        };
        let views = ObjectViews::new(&object, &[], crate::MultiViewConfig::default());
        let lifted = |node: ObjectNode| LiftedObject {
            node,
            evidence: None,
            uncertainty: ObjectUncertainty::default(),
            structural: 0,
            carved: 0,
        };
        for drop in [true, false] {
            let mut cfg = MappingConfig { explain: true, ..MappingConfig::default() };
            cfg.association.drop_same_surface = drop;
            let mut g = SceneGraph::new(GraphConfig::default()).unwrap();
            let first = g.insert_object(chair.clone());
            let mut m = Mapper::new(g, cfg).unwrap();
            let (placed, record, _) = m.associate_and_merge(lifted(sliver()), &views).unwrap();
            let record = record.unwrap();
            assert_eq!(record.candidates[0].rule, Rule::SameSurface);
            if drop {
                assert_eq!((placed, record.outcome), (Placed::Dropped(Rule::SameSurface), Outcome::Dropped));
                assert!(record.describe().contains("dropped (mis-grounded)"), "{}", record.describe());
                assert_eq!(m.graph().num_objects(), 1);
            } else {
                assert!(matches!(placed, Placed::New(id) if id != first), "{placed:?}");
                assert_eq!(record.outcome, Outcome::New);
                assert!(!record.describe().contains("dropped"), "{}", record.describe());
                assert_eq!(m.graph().num_objects(), 2);
            }
            let (placed, record, _) = m.associate_and_merge(lifted(again()), &views).unwrap();
            let record = record.unwrap();
            assert_eq!(
                (placed, record.outcome, record.merged_into),
                (Placed::Merged(first), Outcome::Merged, Some(0))
            );
            assert_eq!(record.stage, Stage::Associate);
        }
    }

    #[test]
    fn an_explain_record_of_many_overlapping_objects_stays_linear_in_size() {
        // Hardening issue, item 25: every object's record listed every overlapping object (a
        // 300-object chunk gave a 93 MB run_report.json and a 21 MB explain.txt).
        let object = ChunkObject {
            id: 1,
            label: "lamp".into(),
            description: String::new(),
            category: "furniture".into(),
            room_type: String::new(),
            views: Vec::new(),
        };
        let views = ObjectViews::new(&object, &[], crate::MultiViewConfig::default());
        let record_of = |others: usize| {
            let mut g = SceneGraph::new(GraphConfig::default()).unwrap();
            // Objects of one place, each of its own kind (one of them the new object's), all seen together.
            for i in 0..others {
                let label = if i == others / 2 { "lamp".to_string() } else { format!("gadget{i}") };
                let d = 0.002 * i as f32;
                g.insert_object(seen_in(
                    node(&label, shell([d, 0.0, 0.0], [0.3 + d, 0.3, 0.6], [true; 5]), 3),
                    30,
                ));
            }
            let mut m = Mapper::new(g, MappingConfig { explain: true, ..MappingConfig::default() }).unwrap();
            let lamp = seen_in(node("lamp", shell([0.0, 0.0, 0.0], [0.3, 0.3, 0.6], [true; 5]), 4), 40);
            let lifted = LiftedObject {
                node: lamp,
                evidence: None,
                uncertainty: ObjectUncertainty::default(),
                structural: 0,
                carved: 0,
            };
            m.associate_and_merge(lifted, &views).unwrap().1.unwrap()
        };
        let (few, many) = (record_of(6), record_of(120));
        assert_eq!((few.candidates.len(), few.candidates_left_out), (6, 0));
        assert_eq!(many.candidates.len(), crate::EXPLAIN_MAX_CANDIDATES);
        assert_eq!(many.candidates.len() + many.candidates_left_out, 120, "every candidate is counted");
        // The one it merged into is always listed.
        let merged = many.merged_into.expect("the lamp is one of them");
        assert!(many.candidates.iter().any(|e| e.candidate == merged), "{}", many.describe());
        assert!(many.describe().contains("and 112 more candidates, not listed"), "{}", many.describe());
        // A record's size is bounded, so a chunk's records grow with its objects, not their pairs.
        let size = |r: &AssociationRecord| serde_json::to_string(r).unwrap().len();
        assert!(size(&many) < 2 * size(&few), "{} vs {}", size(&many), size(&few));
        assert!(many.describe().len() < 2 * few.describe().len());
    }

    #[test]
    fn state_round_trips_through_json() {
        let mut s = MapperState::default();
        s.chunks_done.insert(3);
        s.last_room = Some(zing3d_graph::RoomId(1));
        s.centroid_evidence
            .insert(ObjectId(7), CentroidEvidence { weight: 2.0, weighted_sum: [1.0, 2.0, 3.0] });
        let back: MapperState = serde_json::from_str(&serde_json::to_string(&s).unwrap()).unwrap();
        assert_eq!(back, s);
        assert_eq!(s.centroid_evidence[&ObjectId(7)].centroid(), Some(Point3::new(0.5, 1.0, 1.5)));
        let bad = MapperState { version: 99, ..Default::default() };
        assert!(
            Mapper::resume(SceneGraph::new(GraphConfig::default()).unwrap(), bad, MappingConfig::default())
                .is_err()
        );
    }
}
