//! The incremental engine: one call per chunk, reading like the method.
//!
//! ```text
//! process_chunk(chunk 2D graph, chunk frames):
//!   room      <- the chunk's room type, told apart from other rooms of that type by where the camera is
//!   structure <- floor, ceiling and walls, updated with the chunk's frames
//!   for each chunk object:
//!     ground  <- per view, the candidate depth layer the object's other views agree with
//!     lift    <- back-project, drop structural points, carve with the other views' boxes, cluster
//!     match   <- the graph object the evidence says it is (association rules), if any
//!     merge into the match, or insert as a new object; hang it under its room
//!   relate    <- the chunk's relations between the global objects
//!   heal      <- re-check nearby pairs as their geometry improved; merge the ones now clearly one
//!   check     <- distances and geometric checks of the touched relations
//!   rooms     <- refresh room extents
//! ```

use std::borrow::Cow;
use std::collections::{BTreeMap, BTreeSet};
use std::time::Instant;

use serde::{Deserialize, Serialize};
use zing3d_geometry::nalgebra::{Point3, Vector3};
use zing3d_geometry::{Aabb, Frame, GravityBox, KdTree, PointCloud, Pose, WorldUp};
use zing3d_graph::{CheckStatus, ObjectId, ObjectNode, Observation, RoomId, RoomNode, SceneGraph};
use zing3d_scene2d::{ChunkGraph, ChunkObject, PredicateKind, normalize_predicate, normalize_room_type};

use crate::association::{
    Context, Evidence, Measured, ObjectUncertainty, decide, label_similarity, object_size, shown_side_by_side,
};
use crate::config::{AssociationConfig, CentroidMethod, MappingConfig};
use crate::error::{MappingError, Result};
use crate::grounding::{Grounder, Grounding, grounder};
use crate::lift::{Lifted, LiftedView, clean, integrate};
use crate::multiview::ObjectViews;
use crate::relations::check_predicate;
use crate::semantics::{HeadNounSimilarity, LabelSimilarity};
use crate::structure::{Structure, StructureState};

/// The format name of a saved [`MapperState`].
pub const MAPPER_STATE_FORMAT: &str = "zing3d-mapper-state";
/// The version of a saved [`MapperState`] (2: structure model and position uncertainty).
pub const MAPPER_STATE_VERSION: u32 = 2;

/// At most this many of a candidate's points are projected into the new object's views.
const SEEN_INSIDE_SAMPLES: usize = 200;

/// What the engine remembers besides the graph (saved with checkpoints, so a resumed run ends with the
/// same graph as an uninterrupted one).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct MapperState {
    /// [`MAPPER_STATE_FORMAT`].
    pub format: String,
    /// [`MAPPER_STATE_VERSION`].
    pub version: u32,
    /// Chunks already applied.
    pub chunks_done: BTreeSet<usize>,
    /// The room of the last applied chunk, for room adjacency.
    pub last_room: Option<RoomId>,
    /// Per object: the support-weighted sum of its chunk centroids, from which its centroid is taken.
    pub centroid_evidence: BTreeMap<ObjectId, CentroidEvidence>,
    /// Per object: how well its position is known.
    #[serde(default)]
    pub uncertainty: BTreeMap<ObjectId, ObjectUncertainty>,
    /// The structural-surface model.
    #[serde(default)]
    pub structure: StructureState,
}

/// Evidence for an object's centroid: each chunk that saw it contributes its own robust centroid
/// (support-weighted geometric median of the chunk's cloud), weighted by the pixels that supported it
/// times the quality of the views that saw them (border-cut and far views count less). Surfaces seen
/// often and closely count more than a sliver seen once, as in the paper's average of all masked
/// points, while each chunk's median resists its mask bleed.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct CentroidEvidence {
    /// Total support (pixels), summed over chunks.
    pub weight: f64,
    /// Support-weighted sum of chunk centroids, metres.
    pub weighted_sum: [f64; 3],
}

impl CentroidEvidence {
    fn add(&mut self, other: &CentroidEvidence) {
        self.weight += other.weight;
        for a in 0..3 {
            self.weighted_sum[a] += other.weighted_sum[a];
        }
    }

    /// The evidence's centroid, if it has any weight.
    pub fn centroid(&self) -> Option<Point3<f64>> {
        (self.weight > 0.0).then(|| {
            Point3::new(self.weighted_sum[0], self.weighted_sum[1], self.weighted_sum[2]) / self.weight
        })
    }
}

impl Default for MapperState {
    fn default() -> Self {
        Self {
            format: MAPPER_STATE_FORMAT.into(),
            version: MAPPER_STATE_VERSION,
            chunks_done: BTreeSet::new(),
            last_room: None,
            centroid_evidence: BTreeMap::new(),
            uncertainty: BTreeMap::new(),
            structure: StructureState::default(),
        }
    }
}

/// Seconds spent in each stage of one chunk.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct StageTimings {
    /// Updating the floor, ceiling and wall model with the chunk's frames.
    #[serde(default)]
    pub structure_s: f64,
    /// Grounding every view (layer candidates and their choice).
    pub grounding_s: f64,
    /// Back-projection, structure removal, carving and cleaning.
    pub lifting_s: f64,
    /// Association, merging and healing.
    pub merging_s: f64,
    /// Relations: distances and checks.
    pub relations_s: f64,
    /// Rooms.
    pub rooms_s: f64,
}

impl StageTimings {
    /// Sum of the stages, seconds.
    pub fn total_s(&self) -> f64 {
        self.structure_s
            + self.grounding_s
            + self.lifting_s
            + self.merging_s
            + self.relations_s
            + self.rooms_s
    }
}

/// Runs `f`, adding its wall time to `slot`.
fn timed<T>(slot: &mut f64, f: impl FnOnce() -> T) -> T {
    let t = Instant::now();
    let out = f();
    *slot += t.elapsed().as_secs_f64();
    out
}

/// One association decision and its evidence (recorded when [`MappingConfig::explain`] is set).
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct AssociationRecord {
    /// `associate` (a chunk object against the graph) or `heal` (two graph objects).
    pub stage: String,
    /// The chunk object, when associating.
    pub chunk_object: Option<u32>,
    /// The graph object, when healing.
    pub object: Option<u32>,
    /// The label of the object being matched.
    pub label: String,
    /// The graph object it was merged into, if any.
    pub merged_into: Option<u32>,
    /// Every candidate considered, with its evidence and verdict.
    pub candidates: Vec<Evidence>,
}

impl AssociationRecord {
    /// The decision in words: one line for the object, one per candidate with the evidence that
    /// decided it.
    pub fn describe(&self) -> String {
        use std::fmt::Write as _;
        let who = match (self.chunk_object, self.object) {
            (Some(c), _) => format!("chunk object {c}"),
            (None, Some(o)) => format!("graph object #{o}"),
            (None, None) => "object".into(),
        };
        let dropped = self.merged_into.is_none() && self.candidates.iter().any(|e| e.same_surface);
        let mut out = match self.merged_into {
            Some(m) => format!("{} {who} {:?}: merged into #{m}\n", self.stage, self.label),
            None if dropped => format!("{} {who} {:?}: dropped (mis-grounded)\n", self.stage, self.label),
            None if self.stage == "heal" => format!("{} {who} {:?}: kept apart\n", self.stage, self.label),
            None => format!("{} {who} {:?}: new object\n", self.stage, self.label),
        };
        for e in &self.candidates {
            let _ = writeln!(
                out,
                "    #{} {:?}: {} {} (label {:.2}, description {:.2}, points {:.2}, boxes {:.2}, gap {:.2} m, \
                 centroids {:.2} m, tolerance {:.2} m{}{})",
                e.candidate,
                e.candidate_label,
                if e.accepted { "ACCEPTED:" } else { "refused:" },
                e.verdict,
                e.label,
                e.description,
                e.point_overlap,
                e.box_overlap,
                e.gap_m,
                e.centroid_distance_m,
                e.tolerance_m,
                if e.crowded { ", crowded" } else { "" },
                e.seen_inside.map(|s| format!(", seen inside {s:.2}")).unwrap_or_default()
            );
        }
        out
    }
}

/// What one chunk did to the graph.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct ChunkReport {
    /// The chunk.
    pub chunk_index: usize,
    /// Objects in the 2D graph.
    pub objects_in: usize,
    /// Objects lifted to 3D.
    pub objects_lifted: usize,
    /// New graph objects.
    pub objects_new: usize,
    /// Chunk objects merged into existing graph objects.
    pub objects_matched: usize,
    /// Duplicates merged by the healing pass.
    pub duplicates_merged: usize,
    /// Rooms of one type joined because they had grown into each other.
    #[serde(default)]
    pub rooms_merged: usize,
    /// Rooms dropped because nothing was left in them (see `docs/mapping.md`).
    #[serde(default)]
    pub rooms_dropped: usize,
    /// Relations added (support increments).
    pub relations_added: usize,
    /// Chunk object id -> graph object id.
    pub assignments: BTreeMap<u32, u32>,
    /// Per-stage time.
    pub timings: StageTimings,
    /// What was dropped or doubtful, one line each.
    pub warnings: Vec<String>,
    /// Association decisions with their evidence (only with [`MappingConfig::explain`]).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub associations: Vec<AssociationRecord>,
}

/// The working set of one chunk: which graph objects it touched, what its objects became, which
/// relations it stated.
#[derive(Debug, Default)]
struct ChunkWork {
    touched: BTreeSet<ObjectId>,
    assigned: BTreeMap<u32, ObjectId>,
    stated: BTreeSet<(ObjectId, ObjectId, String)>,
}

impl ChunkWork {
    /// `gone` was merged into `keep`.
    fn absorbed(&mut self, keep: ObjectId, gone: ObjectId) {
        self.touched.remove(&gone);
        self.touched.insert(keep);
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

/// A chunk object lifted to 3D, ready to associate.
struct LiftedObject {
    node: ObjectNode,
    evidence: Option<CentroidEvidence>,
    uncertainty: ObjectUncertainty,
    structural: usize,
    carved: usize,
}

/// What grounding and lifting make of one chunk object, without touching the graph: for tests, tools
/// and people debugging a map.
#[derive(Debug, Clone)]
pub struct ObjectPreview {
    /// Per grounded view: its frame's position in the chunk and the chosen grounding.
    pub groundings: Vec<(usize, Grounding)>,
    /// The lifted, cleaned cloud (world frame); `None` when too little was left.
    pub cloud: Option<PointCloud>,
    /// The centroid the chunk would contribute.
    pub centroid: Option<Point3<f64>>,
    /// Voxels dropped as floor, ceiling or wall.
    pub structural_voxels: usize,
    /// Voxels carved by the other views.
    pub carved_voxels: usize,
    /// Position uncertainty of this observation, metres.
    pub sigma_m: f64,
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
        let groundings = self.ground(object, frames, &views, &mut warnings);
        let lifted = if groundings.is_empty() {
            None
        } else {
            self.lift(object, 0, frames, &groundings, &views, &mut warnings)?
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

    /// Consumes the engine, returning the graph.
    pub fn into_graph(self) -> SceneGraph {
        self.graph
    }

    /// Whether chunk `index` was already applied.
    pub fn is_done(&self, chunk_index: usize) -> bool {
        self.state.chunks_done.contains(&chunk_index)
    }

    /// Applies one chunk: its 2D scene graph and its frames (in the chunk's order).
    pub fn process_chunk(&mut self, chunk: &ChunkGraph, frames: &[Frame]) -> Result<ChunkReport> {
        let ci = chunk.chunk_index;
        if frames.len() != chunk.frames.len() {
            return Err(MappingError::Chunk {
                chunk: ci,
                message: format!("{} frames given for a chunk of {}", frames.len(), chunk.frames.len()),
            });
        }
        let mut report =
            ChunkReport { chunk_index: ci, objects_in: chunk.objects.len(), ..Default::default() };
        if frames.is_empty() {
            self.state.chunks_done.insert(ci);
            return Ok(report);
        }
        let mut work = ChunkWork::default();
        let tm = &mut report.timings;
        let (chunk_room, founded, camera_mean) = timed(&mut tm.rooms_s, || self.place_chunk(chunk, frames))?;
        timed(&mut tm.structure_s, || self.structure.observe(frames));
        for object in &chunk.objects {
            let object = &in_depth_pixels(object, frames);
            let views = ObjectViews::new(object, frames, self.config.multiview);
            let groundings = timed(&mut report.timings.grounding_s, || {
                self.ground(object, frames, &views, &mut report.warnings)
            });
            if groundings.is_empty() {
                report.warnings.push(format!(
                    "chunk {ci} object {} ({}): no view could be grounded",
                    object.id, object.label
                ));
                continue;
            }
            let lifted = timed(&mut report.timings.lifting_s, || {
                self.lift(object, ci, frames, &groundings, &views, &mut report.warnings)
            })?;
            let Some(lifted) = lifted else { continue };
            let (placed, matched, record) =
                timed(&mut report.timings.merging_s, || self.associate_and_merge(lifted, &views))?;
            report.associations.extend(record);
            let Some(id) = placed else {
                report.warnings.push(format!(
                    "chunk {ci} object {} ({}): grounded on the surface of an object the same frame showed \
                     apart (occluded behind it?): dropped",
                    object.id, object.label
                ));
                continue;
            };
            if matched {
                report.objects_matched += 1;
            } else {
                report.objects_new += 1;
            }
            report.objects_lifted += 1;
            work.assigned.insert(object.id, id);
            work.touched.insert(id);
            timed(&mut report.timings.rooms_s, || {
                self.assign_room(object, id, &chunk.room_type, chunk_room, camera_mean)
            })?;
        }
        report.relations_added =
            timed(&mut report.timings.relations_s, || self.relate(chunk, &mut work, &mut report.warnings))?;
        let healed = timed(&mut report.timings.merging_s, || self.heal(&mut work, &mut report.associations))?;
        report.duplicates_merged = healed;
        let viewpoint = frames[frames.len() / 2].world_from_camera;
        let up = self.graph.config().world_up;
        timed(&mut report.timings.relations_s, || {
            self.check_relations(&work.touched, &work.stated, &viewpoint, &up)
        })?;
        let (chunk_room, merged, dropped) = timed(&mut report.timings.rooms_s, || {
            self.refresh_rooms(&work.touched);
            self.tidy_rooms(chunk_room, founded, &work.touched)
        })?;
        report.rooms_merged = merged;
        report.rooms_dropped = dropped;
        report.assignments = work.assigned.iter().map(|(k, v)| (*k, v.0)).collect();
        self.state.last_room = Some(chunk_room);
        self.state.chunks_done.insert(ci);
        self.state.structure = self.structure.state();
        Ok(report)
    }

    /// The chunk's room (from the room type and where the camera was), grown by the camera positions
    /// and joined to the previous chunk's room. Returns it, whether this chunk founded it, and the mean
    /// camera position.
    fn place_chunk(&mut self, chunk: &ChunkGraph, frames: &[Frame]) -> Result<(RoomId, bool, Point3<f64>)> {
        let cameras: Vec<Point3<f64>> =
            frames.iter().map(|f| Point3::from(f.world_from_camera.translation.vector)).collect();
        let camera_mean =
            Point3::from(cameras.iter().map(|p| p.coords).sum::<Vector3<f64>>() / cameras.len() as f64);
        let rooms_before = self.graph.num_rooms();
        let room = self.resolve_room(&chunk.room_type, &camera_mean)?;
        let founded = self.graph.num_rooms() > rooms_before;
        self.grow_room(room, &cameras);
        if let Some(last) = self.state.last_room
            && last != room
        {
            self.graph.add_room_adjacency(last, room)?;
        }
        Ok((room, founded, camera_mean))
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
        let mv = &self.config.multiview;
        let mut out = Vec::new();
        let mut vi = 0usize;
        for view in &object.views {
            let Some(frame) = frames.get(view.frame) else {
                warnings
                    .push(format!("object {}: view of frame {} outside the chunk", object.id, view.frame));
                continue;
            };
            let mut candidates = self.grounder.candidates(frame, view);
            let pick = if candidates.len() <= 1 || !mv.layer_agreement {
                0
            } else {
                let mut best = (f64::NEG_INFINITY, 0usize);
                for (rank, c) in candidates.iter().enumerate() {
                    let score = views.layer_agreement(vi, c);
                    let n = score.points.len().max(1) as f64;
                    let structural =
                        score.points.iter().filter(|p| self.structure.is_structural(p)).count() as f64 / n;
                    let s = score.votes.balance()
                        - mv.structural_penalty * structural
                        - mv.continuation_penalty * f64::from(c.continuation)
                        + mv.coverage_bonus * f64::from(c.coverage)
                        + if rank == 0 { mv.density_prior } else { 0.0 };
                    tracing::debug!(
                        "object {} ({}) frame {}: layer {rank} at {:.2} m, {} px: balance {:.2}, structural {:.2}, \
                         continuation {:.2}, coverage {:.2}, score {s:.2}",
                        object.id,
                        object.label,
                        frame.name,
                        c.seed_depth_m,
                        c.pixels,
                        score.votes.balance(),
                        structural,
                        c.continuation,
                        c.coverage
                    );
                    if s > best.0 {
                        best = (s, rank);
                    }
                }
                best.1
            };
            vi += 1;
            if pick < candidates.len() {
                out.push((view.frame, candidates.swap_remove(pick)));
            }
        }
        out
    }

    /// Lifts the grounded views: back-projection into one voxel grid, structural points dropped,
    /// points the other views see outside the boxes carved, the largest cluster kept. `None` (with a
    /// warning) when too little is left.
    fn lift(
        &self,
        object: &ChunkObject,
        ci: usize,
        frames: &[Frame],
        groundings: &[(usize, Grounding)],
        views: &ObjectViews<'_>,
        warnings: &mut Vec<String>,
    ) -> Result<Option<LiftedObject>> {
        let cfg = &self.config;
        let lifted_views: Vec<LiftedView<'_>> =
            groundings.iter().map(|(i, g)| LiftedView { frame: &frames[*i], grounding: g }).collect();
        let raw = integrate(&lifted_views, &cfg.lift, cfg.depth_layer.pixel_stride)?;
        let (mut keep, _) = self.structure.keep_indices(&raw.cloud.points);
        let kept: Vec<Point3<f32>> = keep.iter().map(|&i| raw.cloud.points[i]).collect();
        let support = self.structure.support_surface_indices(&kept);
        if !support.is_empty() {
            let drop: BTreeSet<usize> = support.into_iter().collect();
            keep = keep.into_iter().enumerate().filter(|(k, _)| !drop.contains(k)).map(|(_, i)| i).collect();
        }
        let structural = raw.cloud.len() - keep.len();
        let cloud = raw.cloud.select(&keep);
        let counts: Vec<u32> = keep.iter().map(|&i| raw.counts[i]).collect();
        let (keep, quality) = views.carve(&cloud.points);
        let carved = cloud.len() - keep.len();
        let support: Vec<f32> = keep.iter().zip(&quality).map(|(&i, &q)| counts[i] as f32 * q).collect();
        let lifted: Lifted = clean(cloud.select(&keep), support, raw.view_points, &cfg.lift)?;
        if lifted.cloud.len() < cfg.lift.min_points {
            warnings.push(format!(
                "chunk {ci} object {} ({}): {} points after cleaning, fewer than {}: dropped",
                object.id,
                object.label,
                lifted.cloud.len(),
                cfg.lift.min_points
            ));
            return Ok(None);
        }
        let evidence =
            zing3d_geometry::weighted_robust_centroid(&lifted.cloud.points, &lifted.support).map(|c| {
                let w: f64 = lifted.support.iter().map(|&s| f64::from(s)).sum();
                CentroidEvidence { weight: w, weighted_sum: [c.x * w, c.y * w, c.z * w] }
            });
        let mean_depth = groundings.iter().map(|(_, g)| f64::from(g.seed_depth_m)).sum::<f64>()
            / groundings.len().max(1) as f64;
        let uncertainty = ObjectUncertainty::of_observation(
            &cfg.association,
            mean_depth,
            groundings.len(),
            views.border_cut_share(),
        );
        let up = self.graph.config().world_up;
        let Some(mut node) = ObjectNode::from_cloud(&object.label, lifted.cloud, up) else {
            warnings.push(format!("chunk {ci} object {}: no finite points", object.id));
            return Ok(None);
        };
        node.category = object.category.clone();
        node.descriptions.push(object.description.clone());
        node.sources.insert(zing3d_graph::ChunkSource { chunk: ci as u32, chunk_object: object.id });
        node.confidence = 1.0 - (-(groundings.len() as f64) / 3.0).exp();
        for ((i, g), n) in groundings.iter().zip(&lifted.view_points) {
            let b = object.views.iter().find(|v| v.frame == *i).map(|v| v.box_px);
            node.observations.push(Observation {
                chunk: ci as u32,
                frame_index: frames[*i].index as u32,
                frame_name: frames[*i].name.clone(),
                bbox_px: b
                    .map_or([0.0; 4], |b| [b.x_min as f32, b.y_min as f32, b.x_max as f32, b.y_max as f32]),
                mask_pixels: g.pixels as u32,
                num_points: *n as u32,
            });
        }
        Ok(Some(LiftedObject { node, evidence, uncertainty, structural, carved }))
    }

    /// Finds the graph object the lifted object is, merges it there or inserts it; returns its id
    /// (`None` when it was dropped as mis-grounded on another object's surface), whether it was merged,
    /// and the decision's record (with [`MappingConfig::explain`]).
    fn associate_and_merge(
        &mut self,
        lifted: LiftedObject,
        views: &ObjectViews<'_>,
    ) -> Result<(Option<ObjectId>, bool, Option<AssociationRecord>)> {
        let sigma = lifted.uncertainty.sigma_m(self.config.association.sigma_default_m);
        let (found, candidates) = self.find_match(&lifted.node, sigma, Some(views), 0.0);
        let chunk_object = lifted.node.sources.iter().next().map(|s| s.chunk_object);
        let label = lifted.node.label().to_string();
        let record = |merged_into: Option<u32>, candidates: Vec<Evidence>| AssociationRecord {
            stage: "associate".into(),
            chunk_object,
            object: None,
            label: label.clone(),
            merged_into,
            candidates,
        };
        if found.is_none()
            && self.config.association.drop_same_surface
            && candidates.iter().any(|e| e.same_surface)
        {
            return Ok((None, false, self.config.explain.then(|| record(None, candidates))));
        }
        let id = match found {
            Some(existing) => {
                let new_id = self.graph.try_insert_object(lifted.node)?;
                self.graph.merge_objects(existing, new_id)?;
                existing
            }
            None => self.graph.try_insert_object(lifted.node)?,
        };
        let record = self.config.explain.then(|| record(found.map(|f| f.0), candidates));
        if let Some(e) = lifted.evidence {
            self.state.centroid_evidence.entry(id).or_default().add(&e);
        }
        self.state.uncertainty.entry(id).or_default().add(&lifted.uncertainty);
        self.apply_centroid(id)?;
        Ok((Some(id), found.is_some(), record))
    }

    /// Hangs the object under its room: the chunk's room, or a room of the object's own type near it.
    fn assign_room(
        &mut self,
        object: &ChunkObject,
        id: ObjectId,
        chunk_room_type: &str,
        chunk_room: RoomId,
        camera_mean: Point3<f64>,
    ) -> Result<()> {
        let room_type = if object.room_type.trim().is_empty() { chunk_room_type } else { &object.room_type };
        let room = if normalize_room_type(room_type) == normalize_room_type(chunk_room_type) {
            chunk_room
        } else {
            let c = self.graph.object(id).map(|o| o.centroid()).unwrap_or(camera_mean);
            self.resolve_room(room_type, &c)?
        };
        self.graph.set_object_room(id, Some(room))?;
        Ok(())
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

    /// Healing: re-checks the touched objects against their neighbours (their geometry has grown) and
    /// merges the pairs now clearly one object. Returns how many merges it made.
    fn heal(&mut self, work: &mut ChunkWork, records: &mut Vec<AssociationRecord>) -> Result<usize> {
        if !self.config.association.heal {
            return Ok(0);
        }
        let mut merged = 0usize;
        let mut queue: Vec<ObjectId> = work.touched.iter().copied().collect();
        while let Some(id) = queue.pop() {
            let Some(node) = self.graph.object(id) else { continue };
            let sigma = self.sigma_of(id);
            let extra = self.config.association.dedupe_extra_overlap;
            let (found, candidates) = self.find_match(node, sigma, None, extra);
            if self.config.explain && !candidates.is_empty() {
                records.push(AssociationRecord {
                    stage: "heal".into(),
                    chunk_object: None,
                    object: Some(id.0),
                    label: node.label().to_string(),
                    merged_into: found.map(|f| f.0),
                    candidates,
                });
            }
            let Some(other) = found else { continue };
            let (keep, gone) = if other < id { (other, id) } else { (id, other) };
            self.graph.merge_objects(keep, gone)?;
            if let Some(e) = self.state.centroid_evidence.remove(&gone) {
                self.state.centroid_evidence.entry(keep).or_default().add(&e);
            }
            if let Some(u) = self.state.uncertainty.remove(&gone) {
                self.state.uncertainty.entry(keep).or_default().add(&u);
            }
            self.apply_centroid(keep)?;
            work.absorbed(keep, gone);
            merged += 1;
            queue.retain(|x| *x != gone);
            queue.push(keep);
        }
        Ok(merged)
    }

    /// Refreshes the extents of the rooms of the touched objects.
    fn refresh_rooms(&mut self, touched: &BTreeSet<ObjectId>) {
        let rooms: BTreeSet<RoomId> =
            touched.iter().filter_map(|id| self.graph.object(*id).and_then(|o| o.room())).collect();
        for room in rooms {
            self.grow_room_with_objects(room);
        }
    }

    /// Joins rooms of one type that have grown into each other. A room is founded where a chunk's
    /// cameras are farther than `rooms.join_distance_m` from the rooms of its type; as the rooms grow
    /// with later chunks, one can come to lie within another. Two rooms of one type are one when at
    /// least `rooms.merge_overlap` of the smaller footprint (in the plane across up) lies in the
    /// other's. Only the chunk's room and the rooms of the objects it touched are checked against the
    /// others. The older room (lower id) is kept. Returns the merges in order, as (kept, gone).
    fn join_overlapping_rooms(
        &mut self,
        chunk_room: RoomId,
        touched: &BTreeSet<ObjectId>,
    ) -> Result<Vec<(RoomId, RoomId)>> {
        let mut check: BTreeSet<RoomId> =
            touched.iter().filter_map(|id| self.graph.object(*id).and_then(|o| o.room())).collect();
        check.insert(chunk_room);
        let mut merges = Vec::new();
        while let Some((keep, gone)) = self.overlapping_room_pair(&check) {
            self.graph.merge_rooms(keep, gone)?;
            check.remove(&gone);
            check.insert(keep);
            merges.push((keep, gone));
        }
        Ok(merges)
    }

    /// The end of a chunk for the rooms. A room this chunk `founded` that none of its objects went to
    /// is dropped, and the chunk counts as still in the previous chunk's room: a room type alone, with
    /// no object in it, does not found a room (the model named the room the camera looked into, or
    /// erred). Then it joins the rooms that grew into each other, drops the rooms left with nothing,
    /// and makes the instance numbers of the types it changed consecutive again. Returns the chunk's
    /// room (after these), and how many rooms were joined and dropped.
    fn tidy_rooms(
        &mut self,
        chunk_room: RoomId,
        founded: bool,
        touched: &BTreeSet<ObjectId>,
    ) -> Result<(RoomId, usize, usize)> {
        let mut types = BTreeSet::new();
        let mut chunk_room = chunk_room;
        let mut unfounded = 0usize;
        if let Some(previous) = self.state.last_room
            && founded
            && previous != chunk_room
            && self.graph.contains_room(previous)
            && self.graph.room_objects(chunk_room).next().is_none()
            && let Some(room) = self.graph.remove_room(chunk_room)
        {
            types.insert(room.room_type);
            chunk_room = previous;
            unfounded = 1;
        }
        let merges = self.join_overlapping_rooms(chunk_room, touched)?;
        let chunk_room =
            merges.iter().fold(chunk_room, |room, &(keep, gone)| if room == gone { keep } else { room });
        types.extend(
            merges.iter().filter_map(|(keep, _)| self.graph.room(*keep).map(|r| r.room_type.clone())),
        );
        let dropped = self.drop_abandoned_rooms(chunk_room);
        types.extend(dropped.iter().cloned());
        for t in types {
            let ids: Vec<RoomId> =
                self.graph.rooms().filter(|(_, r)| r.room_type == t).map(|(id, _)| id).collect();
            for (n, id) in (1u32..).zip(ids) {
                if self.graph.room(id).is_some_and(|r| r.instance != Some(n))
                    && let Some(r) = self.graph.room_mut(id)
                {
                    r.instance = Some(n);
                }
            }
        }
        Ok((chunk_room, merges.len(), unfounded + dropped.len()))
    }

    /// Removes the rooms that hold no object and were never a chunk's room (no adjacency: the
    /// cameras never stood in them), except `chunk_room`. Such a room was founded for one object whose
    /// chunk named another room type for it than the room it already hung under, and that object has
    /// since moved on. Returns the types of the rooms removed.
    fn drop_abandoned_rooms(&mut self, chunk_room: RoomId) -> Vec<String> {
        let adjacent: BTreeSet<RoomId> =
            self.graph.room_adjacencies().flat_map(|((a, b), _)| [a, b]).collect();
        let abandoned: Vec<RoomId> = self
            .graph
            .rooms()
            .map(|(id, _)| id)
            .filter(|id| {
                *id != chunk_room && !adjacent.contains(id) && self.graph.room_objects(*id).next().is_none()
            })
            .collect();
        abandoned.into_iter().filter_map(|id| self.graph.remove_room(id).map(|r| r.room_type)).collect()
    }

    /// The first pair (lower id, higher id) of rooms of one type, one of them in `check`, whose
    /// footprints overlap by at least `rooms.merge_overlap` of the smaller one.
    fn overlapping_room_pair(&self, check: &BTreeSet<RoomId>) -> Option<(RoomId, RoomId)> {
        let up = self.graph.config().world_up;
        let min_share = self.config.rooms.merge_overlap;
        let footprints: Vec<(RoomId, &str, GravityBox)> = self
            .graph
            .rooms()
            .filter_map(|(id, r)| Some((id, r.room_type.as_str(), room_footprint(&r.extent?, up)?)))
            .collect();
        for (r, room_type, a) in footprints.iter().filter(|(id, ..)| check.contains(id)) {
            for (q, other_type, b) in &footprints {
                if q == r || other_type != room_type {
                    continue;
                }
                let smaller = footprint_area(a).min(footprint_area(b));
                if smaller > 0.0 && a.footprint_overlap_area(b) / smaller >= min_share {
                    return Some(((*r).min(*q), (*r).max(*q)));
                }
            }
        }
        None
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

    fn sigma_of(&self, id: ObjectId) -> f64 {
        let d = self.config.association.sigma_default_m;
        self.state.uncertainty.get(&id).map_or(d, |u| u.sigma_m(d))
    }

    /// The best graph object that `node` is the same physical object as, if any, and the evidence on
    /// every candidate. `views` are the node's chunk views where it is new (not when healing); `extra`
    /// raises the overlap thresholds.
    fn find_match(
        &self,
        node: &ObjectNode,
        node_sigma_m: f64,
        views: Option<&ObjectViews<'_>>,
        extra: f64,
    ) -> (Option<ObjectId>, Vec<Evidence>) {
        let cfg = &self.config.association;
        let voxel_m = self.graph.config().voxel_size_m;
        let ctx = Context { config: cfg, voxel_m, extra_overlap: extra, adjacency: views.is_some() };
        let margin = if cfg.uncertainty_tolerance || cfg.proximity {
            cfg.search_margin_m.max(cfg.max_tolerance_m)
        } else {
            cfg.search_margin_m
        };
        let mut out = Vec::new();
        let mut best: Option<(f64, ObjectId)> = None;
        for cand in self.graph.objects_near(node.bbox(), margin) {
            let Some(other) = self.graph.object(cand) else { continue };
            if std::ptr::eq(other, node) {
                continue;
            }
            // Cheap vetoes first: the expensive evidence is only gathered for plausible candidates.
            let shared = shown_side_by_side(node, other, cfg.whole_chunk_veto);
            let label = label_similarity(self.similarity.as_ref(), node, other);
            let near = node.bbox().distance_to_box(other.bbox()) <= cfg.search_margin_m;
            let overlap = if !shared && label >= cfg.min_label && near {
                overlap(node, other, cfg, voxel_m)
            } else {
                (0.0, 0.0)
            };
            let strong = !shared && label >= cfg.strong_label;
            let seen_inside = match views {
                Some(v) if strong => seen_inside_share(v, other, cfg.seen_inside_points),
                _ => None,
            };
            let crowded = strong && self.crowded(node, cand, other, node_sigma_m);
            let measured = Measured { label, shown_together: shared, overlap, seen_inside, crowded };
            let e = decide(&ctx, node, node_sigma_m, cand, other, self.sigma_of(cand), measured);
            if e.accepted && best.is_none_or(|(s, _)| e.score > s) {
                best = Some((e.score, cand));
            }
            out.push(e);
        }
        (best.map(|(_, id)| id), out)
    }

    /// Whether other objects of `node`'s kind stand close to the candidate (besides it and `node`).
    fn crowded(&self, node: &ObjectNode, cand_id: ObjectId, cand: &ObjectNode, node_sigma_m: f64) -> bool {
        let cfg = &self.config.association;
        let tol =
            (cfg.tolerance_sigmas * node_sigma_m.hypot(self.sigma_of(cand_id))).min(cfg.max_tolerance_m);
        let radius = cfg.crowd_radius_factor * object_size(cand).max(tol);
        self.graph.objects_near(cand.bbox(), radius).into_iter().any(|id| {
            id != cand_id
                && self.graph.object(id).is_some_and(|o| {
                    !std::ptr::eq(o, node)
                        && (o.centroid() - cand.centroid()).norm() <= radius + object_size(o) / 2.0
                        && label_similarity(self.similarity.as_ref(), node, o) >= cfg.strong_label
                })
        })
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

    /// The room of type `room_type` around `position`: an existing one within the join distance, or a new
    /// one.
    fn resolve_room(&mut self, room_type: &str, position: &Point3<f64>) -> Result<RoomId> {
        let t = normalize_room_type(room_type);
        let mut best: Option<(f64, RoomId)> = None;
        let mut same_type = 0u32;
        for (id, room) in self.graph.rooms() {
            if room.room_type != t {
                continue;
            }
            same_type += 1;
            let d = room.extent.map_or(f64::INFINITY, |e| e.distance_to_point(position));
            if best.is_none_or(|(bd, _)| d < bd) {
                best = Some((d, id));
            }
        }
        match best {
            Some((d, id)) if d <= self.config.rooms.join_distance_m => Ok(id),
            _ => Ok(self.graph.try_insert_room(RoomNode::new(&t).with_instance(same_type + 1))?),
        }
    }

    fn grow_room(&mut self, room: RoomId, points: &[Point3<f64>]) {
        let Some(first) = points.first() else { return };
        let mut b = Aabb::new(*first, *first);
        for p in points {
            b = b.union(&Aabb::new(*p, *p));
        }
        if let Some(r) = self.graph.room_mut(room) {
            r.extent = Some(r.extent.map_or(b, |e| e.union(&b)));
        }
    }

    fn grow_room_with_objects(&mut self, room: RoomId) {
        let boxes: Vec<Aabb> = self
            .graph
            .room_objects(room)
            .filter_map(|id| self.graph.object(id).map(|o| *o.bbox()))
            .filter(|b| b.min.iter().chain(b.max.iter()).all(|v| v.is_finite()))
            .collect();
        if let Some(r) = self.graph.room_mut(room) {
            for b in boxes {
                r.extent = Some(r.extent.map_or(b, |e| e.union(&b)));
            }
        }
    }
}

/// How far room extents are grown before their footprints are compared, metres: a room known only
/// from a straight camera path has an extent with no area.
const ROOM_FOOTPRINT_MARGIN_M: f64 = 0.05;

/// A room extent as an upright box, for its footprint in the plane across up.
fn room_footprint(extent: &Aabb, up: WorldUp) -> Option<GravityBox> {
    let corners: Vec<Point3<f32>> =
        extent.inflated(ROOM_FOOTPRINT_MARGIN_M).corners().iter().map(|c| c.cast::<f32>()).collect();
    GravityBox::fit(&corners, up)
}

fn footprint_area(b: &GravityBox) -> f64 {
    4.0 * b.half_extents.x * b.half_extents.y
}

/// Geometric overlap of two objects: (share of points near the other cloud, taking the larger of the two
/// directions; intersection volume of the boxes over the smaller box's volume).
fn overlap(a: &ObjectNode, b: &ObjectNode, cfg: &AssociationConfig, voxel_m: f32) -> (f64, f64) {
    let boxes = {
        // Each point stands for a voxel: grow the boxes by half a voxel so that a surface seen flat (the
        // back of a sofa) still has a volume.
        let half = f64::from(voxel_m) / 2.0;
        let (ba, bb) = (a.bbox().inflated(half), b.bbox().inflated(half));
        let inter = ba.intersection_volume(&bb);
        let small = ba.volume().min(bb.volume());
        if small > 0.0 { (inter / small).clamp(0.0, 1.0) } else { 0.0 }
    };
    let radius = cfg.overlap_radius_voxels * voxel_m;
    let share = |from: &PointCloud, to: &PointCloud| -> f64 {
        if from.is_empty() || to.is_empty() {
            return 0.0;
        }
        let tree = KdTree::new(&to.points);
        let step = (from.len() / cfg.overlap_samples).max(1);
        let (mut hit, mut n) = (0usize, 0usize);
        for p in from.points.iter().step_by(step) {
            n += 1;
            if tree.nearest_one(p).is_some_and(|nb| nb.distance_sq <= radius * radius) {
                hit += 1;
            }
        }
        hit as f64 / n.max(1) as f64
    };
    let points = share(a.cloud(), b.cloud()).max(share(b.cloud(), a.cloud()));
    (points, boxes)
}

/// The object with its boxes in depth pixels. VLM boxes are drawn on the colour image, which may have
/// its own intrinsics (sensors whose colour is not registered to depth, as 7-Scenes'); a box is mapped
/// through the cameras' shared optical axis. VLM masks of such views are dropped (the box stands in).
fn in_depth_pixels<'a>(object: &'a ChunkObject, frames: &[Frame]) -> Cow<'a, ChunkObject> {
    let differs = |i: usize| frames.get(i).is_some_and(|f| f.color_intrinsics.is_some());
    if !object.views.iter().any(|v| differs(v.frame)) {
        return Cow::Borrowed(object);
    }
    let mut o = object.clone();
    for v in &mut o.views {
        let Some(f) = frames.get(v.frame) else { continue };
        let Some(c) = &f.color_intrinsics else { continue };
        let d = &f.intrinsics;
        let (w, h) = (f64::from(f.depth.width()), f64::from(f.depth.height()));
        let mu = |u: f64| (d.cx + d.fx * (u - c.cx) / c.fx).clamp(0.0, w);
        let mv = |y: f64| (d.cy + d.fy * (y - c.cy) / c.fy).clamp(0.0, h);
        let b = v.box_px;
        v.box_px = zing3d_scene2d::PixelBox {
            x_min: mu(b.x_min),
            y_min: mv(b.y_min),
            x_max: mu(b.x_max),
            y_max: mv(b.y_max),
        };
        v.mask = None;
    }
    Cow::Owned(o)
}

/// Where the new object's views see a candidate's points (a sample of them): the share seen inside
/// the new object's boxes, when at least `min_points` are seen at all.
fn seen_inside_share(views: &ObjectViews<'_>, cand: &ObjectNode, min_points: usize) -> Option<f64> {
    let pts = &cand.cloud().points;
    let step = (pts.len() / SEEN_INSIDE_SAMPLES).max(1);
    let (mut inside, mut outside) = (0usize, 0usize);
    for p in pts.iter().step_by(step) {
        let v = views.vote(&p.cast::<f64>(), None);
        if v.agree > v.disagree {
            inside += 1;
        } else if v.disagree > v.agree {
            outside += 1;
        }
    }
    let seen = inside + outside;
    (seen >= min_points.max(1)).then(|| inside as f64 / seen as f64)
}

#[cfg(test)]
mod tests {
    use super::*;
    use zing3d_graph::GraphConfig;

    /// A box-shaped surface sample: points on the faces selected by `faces` (x-, x+, y-, y+, z+).
    fn shell(min: [f32; 3], max: [f32; 3], faces: [bool; 5]) -> PointCloud {
        let mut pts = Vec::new();
        let step = 0.02f32;
        let n = |a: f32, b: f32| ((b - a) / step).round() as i32;
        for i in 0..=n(min[0], max[0]) {
            for j in 0..=n(min[1], max[1]) {
                for k in 0..=n(min[2], max[2]) {
                    let p = [min[0] + i as f32 * step, min[1] + j as f32 * step, min[2] + k as f32 * step];
                    let on = [
                        faces[0] && i == 0,
                        faces[1] && i == n(min[0], max[0]),
                        faces[2] && j == 0,
                        faces[3] && j == n(min[1], max[1]),
                        faces[4] && k == n(min[2], max[2]),
                    ];
                    if on.iter().any(|&b| b) {
                        pts.push(Point3::new(p[0], p[1], p[2]));
                    }
                }
            }
        }
        PointCloud::from_points(pts)
    }

    fn node(label: &str, cloud: PointCloud, chunk: u32) -> ObjectNode {
        let mut n = ObjectNode::from_cloud(label, cloud, WorldUp::z_up()).unwrap();
        n.category = "furniture".into();
        n.sources.insert(zing3d_graph::ChunkSource { chunk, chunk_object: 1 });
        n
    }

    fn mapper_with(existing: ObjectNode) -> Mapper {
        let mut g = SceneGraph::new(GraphConfig::default()).unwrap();
        g.insert_object(existing);
        Mapper::new(g, MappingConfig::default()).unwrap()
    }

    #[test]
    fn two_chairs_side_by_side_stay_two() {
        // Two 0.5 m chairs, 5 cm apart: same label, touching neighbourhoods, no shared volume.
        let all = [true; 5];
        let m = mapper_with(node("wooden chair", shell([0.0, 0.0, 0.0], [0.5, 0.5, 0.9], all), 0));
        let other = node("wooden chair", shell([0.55, 0.0, 0.0], [1.05, 0.5, 0.9], all), 1);
        assert_eq!(m.find_match(&other, 0.04, None, 0.0).0, None);
        // The same chair seen again (shifted 1 cm by pose noise) is found.
        let again = node("chair", shell([0.01, 0.0, 0.0], [0.51, 0.5, 0.9], all), 1);
        assert_eq!(m.find_match(&again, 0.04, None, 0.0).0, Some(ObjectId(0)));
    }

    #[test]
    fn a_sofa_seen_from_two_sides_stays_one() {
        // Front view: the front face and the seat top; back view: the back face. The surfaces barely
        // share points, but the back view's box lies inside the front view's.
        let front =
            node("grey sofa", shell([0.0, 0.0, 0.0], [2.0, 0.9, 0.8], [false, false, true, false, true]), 0);
        let back = node(
            "gray couch",
            shell([0.0, 0.0, 0.0], [2.0, 0.9, 0.8], [false, false, false, true, false]),
            1,
        );
        let m = mapper_with(front);
        assert_eq!(m.find_match(&back, 0.04, None, 0.0).0, Some(ObjectId(0)));
        // A lamp standing in the sofa's box region is not merged into it.
        let lamp = node("floor lamp", shell([1.8, 0.7, 0.0], [1.95, 0.85, 0.8], [true; 5]), 1);
        assert_eq!(m.find_match(&lamp, 0.04, None, 0.0).0, None);
    }

    #[test]
    fn objects_one_frame_showed_side_by_side_are_never_merged() {
        let all = [true; 5];
        let seen_in = |mut n: ObjectNode, frame: u32| {
            n.observations.push(Observation {
                chunk: 3,
                frame_index: frame,
                frame_name: format!("{frame}"),
                bbox_px: [0.0; 4],
                mask_pixels: 100,
                num_points: 100,
            });
            n
        };
        let m = mapper_with(seen_in(node("chair", shell([0.0, 0.0, 0.0], [0.5, 0.5, 0.9], all), 3), 30));
        let same_frame = seen_in(node("chair", shell([0.0, 0.0, 0.0], [0.5, 0.5, 0.9], all), 3), 30);
        assert_eq!(m.find_match(&same_frame, 0.04, None, 0.0).0, None);
        // Two ids of one chunk that never share a frame: the VLM may have failed to associate its
        // views; the geometry decides.
        let other_frame = seen_in(node("chair", shell([0.0, 0.0, 0.0], [0.5, 0.5, 0.9], all), 3), 35);
        assert_eq!(m.find_match(&other_frame, 0.04, None, 0.0).0, Some(ObjectId(0)));
        // The same frame's second chair grounded on the first one's back (a sliver touching it): kept
        // apart, and flagged as lying on its surface, so the chunk drops it.
        let sliver = seen_in(node("chair", shell([0.0, 0.5, 0.5], [0.5, 0.52, 0.9], all), 3), 30);
        let (found, evidence) = m.find_match(&sliver, 0.04, None, 0.0);
        assert_eq!(found, None);
        assert!(evidence[0].same_surface, "{:?}", evidence[0]);
        // A second chair standing beside the first in that frame is not.
        let beside = seen_in(node("chair", shell([0.55, 0.0, 0.0], [1.05, 0.5, 0.9], all), 3), 30);
        let (found, evidence) = m.find_match(&beside, 0.04, None, 0.0);
        assert!(found.is_none() && !evidence[0].same_surface, "{:?}", evidence[0]);
    }

    #[test]
    fn uncertainty_heals_a_far_offset_but_not_two_neighbours() {
        let all = [true; 5];
        let cfg = AssociationConfig::default();
        let far = ObjectUncertainty::of_observation(&cfg, 4.0, 2, 0.0);
        // A vase 4 m away, placed 18 cm apart by two chunks: the clouds do not touch.
        let mut m = mapper_with(node("vase", shell([0.0, 0.0, 0.0], [0.12, 0.12, 0.25], all), 0));
        m.state.uncertainty.insert(ObjectId(0), far);
        let sigma = far.sigma_m(cfg.sigma_default_m);
        let moved = node("white vase", shell([0.18, 0.0, 0.0], [0.3, 0.12, 0.25], all), 1);
        let (found, evidence) = m.find_match(&moved, sigma, None, 0.0);
        assert_eq!(found, Some(ObjectId(0)), "{evidence:?}");
        assert!(evidence[0].verdict.contains("tolerance"), "{}", evidence[0].verdict);
        // Switched off, the same pair stays apart.
        m.config.association.uncertainty_tolerance = false;
        assert_eq!(m.find_match(&moved, sigma, None, 0.0).0, None);
        // Two mugs 20 cm apart, however uncertain, are two: their centroids are two sizes apart.
        let mut m = mapper_with(node("mug", shell([0.0, 0.0, 0.0], [0.08, 0.08, 0.1], all), 0));
        m.state.uncertainty.insert(ObjectId(0), far);
        let other = node("mug", shell([0.2, 0.0, 0.0], [0.28, 0.08, 0.1], all), 1);
        let (found, evidence) = m.find_match(&other, sigma, None, 0.0);
        assert_eq!(found, None, "{evidence:?}");
    }

    #[test]
    fn rooms_of_one_type_that_grow_into_each_other_become_one() {
        let z = 1.5;
        let build = |cfg: MappingConfig| {
            let mut m = Mapper::new(SceneGraph::new(GraphConfig::default()).unwrap(), cfg).unwrap();
            let a = m.resolve_room("bedroom", &Point3::new(0.0, 0.0, z)).unwrap();
            m.grow_room(a, &[Point3::new(0.0, 0.0, z), Point3::new(2.0, 1.0, z)]);
            // 4 m from the first: a room of its own, as the cameras saw it then.
            let c = m.resolve_room("bedroom", &Point3::new(6.0, 0.0, z)).unwrap();
            m.grow_room(c, &[Point3::new(6.0, 0.0, z), Point3::new(7.0, 1.0, z)]);
            let b = m.resolve_room("bedroom", &Point3::new(12.0, 0.0, z)).unwrap();
            // Side by side with the first once it has grown: they share a wall, not a floor.
            m.grow_room(b, &[Point3::new(8.0, 0.0, z), Point3::new(13.0, 1.0, z)]);
            let k = m.resolve_room("kitchen", &Point3::new(1.0, 0.5, z)).unwrap();
            m.grow_room(k, &[Point3::new(0.0, 0.0, z), Point3::new(2.0, 1.0, z)]);
            // The cameras went from one to the next: every room was a chunk's room.
            for (x, y) in [(a, c), (c, b), (b, k)] {
                m.graph.add_room_adjacency(x, y).unwrap();
            }
            // Later chunks grow the first bedroom over the second.
            m.grow_room(a, &[Point3::new(8.0, 3.0, z)]);
            (m, [a, c, b, k])
        };
        let (mut m, [a, c, b, k]) = build(MappingConfig::default());
        assert_eq!(m.graph.num_rooms(), 4);
        assert_eq!(m.tidy_rooms(c, false, &BTreeSet::new()).unwrap(), (a, 1, 0));
        assert!(!m.graph.contains_room(c) && m.graph.contains_room(b) && m.graph.contains_room(k));
        let names: Vec<String> = m.graph.rooms().map(|(_, r)| r.name()).collect();
        assert_eq!(names, ["bedroom #1", "bedroom #2", "kitchen #1"]);
        assert_eq!(m.graph.room(b).unwrap().name(), "bedroom #2");
        // Nothing left to join; checking from the other room finds the same.
        assert!(m.join_overlapping_rooms(b, &BTreeSet::new()).unwrap().is_empty());

        let mut never = MappingConfig::default();
        never.rooms.merge_overlap = 1.01;
        let (mut m, [a, ..]) = build(never);
        assert!(m.join_overlapping_rooms(a, &BTreeSet::new()).unwrap().is_empty());
        assert_eq!(m.graph.num_rooms(), 4);
        let mut bad = MappingConfig::default();
        bad.rooms.merge_overlap = f64::NAN;
        assert!(bad.validate().is_err());
    }

    #[test]
    fn rooms_left_with_nothing_are_dropped_but_rooms_the_cameras_stood_in_stay() {
        let mut m =
            Mapper::new(SceneGraph::new(GraphConfig::default()).unwrap(), MappingConfig::default()).unwrap();
        let p = |x: f64| Point3::new(x, 0.0, 1.5);
        let hall = m.resolve_room("hallway", &p(0.0)).unwrap();
        m.grow_room(hall, &[p(0.0), p(1.0)]);
        let kitchen = m.resolve_room("kitchen", &p(6.0)).unwrap();
        m.grow_room(kitchen, &[p(6.0), p(7.0)]);
        m.graph.add_room_adjacency(hall, kitchen).unwrap();
        // Founded for one object said to be in an office, which has since moved to another room.
        let office = m.resolve_room("office", &p(20.0)).unwrap();
        let office2 = m.resolve_room("office", &p(40.0)).unwrap();
        let lone = m.resolve_room("bedroom", &p(60.0)).unwrap();
        let up = m.graph.config().world_up;
        let cloud = PointCloud::from_points(
            (0..40u8).map(|i| Point3::new(40.0 + f32::from(i) * 0.01, 0.0, 1.0)).collect(),
        );
        let chair = m.graph.insert_object(ObjectNode::from_cloud("chair", cloud, up).unwrap());
        m.graph.set_object_room(chair, Some(office2)).unwrap();
        assert_eq!(m.graph.room(office2).unwrap().name(), "office #2");

        // The hallway holds nothing but the cameras stood in it; the bedroom is this chunk's room.
        let (room, merged, dropped) = m.tidy_rooms(lone, false, &BTreeSet::new()).unwrap();
        assert_eq!((room, merged, dropped), (lone, 0, 1));
        assert!(!m.graph.contains_room(office));
        let names: Vec<String> = m.graph.rooms().map(|(_, r)| r.name()).collect();
        assert_eq!(names, ["hallway #1", "kitchen #1", "office #1", "bedroom #1"]);
    }

    #[test]
    fn a_chunk_room_none_of_its_objects_went_to_is_not_founded() {
        let mut m =
            Mapper::new(SceneGraph::new(GraphConfig::default()).unwrap(), MappingConfig::default()).unwrap();
        let p = |x: f64| Point3::new(x, 0.0, 1.5);
        let up = m.graph.config().world_up;
        let cloud =
            PointCloud::from_points((0..40u8).map(|i| Point3::new(f32::from(i) * 0.01, 0.0, 1.0)).collect());
        let sofa = m.graph.insert_object(ObjectNode::from_cloud("sofa", cloud, up).unwrap());
        let living = m.resolve_room("living room", &p(0.0)).unwrap();
        m.graph.set_object_room(sofa, Some(living)).unwrap();
        m.state.last_room = Some(living);
        // The next chunk says "kitchen" 10 m away, and what it saw went elsewhere.
        let kitchen = m.resolve_room("kitchen", &p(10.0)).unwrap();
        m.graph.add_room_adjacency(living, kitchen).unwrap();
        assert_eq!(m.tidy_rooms(kitchen, true, &BTreeSet::new()).unwrap(), (living, 0, 1));
        assert!(!m.graph.contains_room(kitchen));
        assert_eq!(m.graph.room_adjacencies().count(), 0);
        // A room the chunk joined rather than founded stays, and so does the first chunk's room.
        let kitchen = m.resolve_room("kitchen", &p(10.0)).unwrap();
        m.graph.add_room_adjacency(living, kitchen).unwrap();
        assert_eq!(m.tidy_rooms(kitchen, false, &BTreeSet::new()).unwrap(), (kitchen, 0, 0));
        m.state.last_room = None;
        let hall = m.resolve_room("hallway", &p(30.0)).unwrap();
        assert_eq!(m.tidy_rooms(hall, true, &BTreeSet::new()).unwrap(), (hall, 0, 0));
        // A founded room that an object went to stays.
        m.state.last_room = Some(hall);
        let bath = m.resolve_room("bathroom", &p(50.0)).unwrap();
        m.graph.add_room_adjacency(hall, bath).unwrap();
        m.graph.set_object_room(sofa, Some(bath)).unwrap();
        assert_eq!(m.tidy_rooms(bath, true, &BTreeSet::new()).unwrap(), (bath, 0, 0));
        // The living room, now empty, stays: the cameras stood in it.
        assert!(m.graph.contains_room(living) && m.graph.contains_room(bath));
    }

    #[test]
    fn rooms_of_one_type_are_told_apart_in_space() {
        let mut m =
            Mapper::new(SceneGraph::new(GraphConfig::default()).unwrap(), MappingConfig::default()).unwrap();
        let a = m.resolve_room("Bedroom", &Point3::new(0.0, 0.0, 1.5)).unwrap();
        m.grow_room(a, &[Point3::new(0.0, 0.0, 1.5), Point3::new(2.0, 1.0, 1.5)]);
        // Inside the first bedroom's extent, or just beside it: the same room.
        assert_eq!(m.resolve_room("bedroom", &Point3::new(1.0, 0.5, 1.5)).unwrap(), a);
        assert_eq!(m.resolve_room("bedroom ", &Point3::new(3.0, 1.0, 1.5)).unwrap(), a);
        // Ten metres away: a second bedroom; a kitchen is its own room.
        let b = m.resolve_room("bedroom", &Point3::new(12.0, 0.0, 1.5)).unwrap();
        assert_ne!(a, b);
        assert_eq!(m.graph.room(b).unwrap().name(), "bedroom #2");
        let k = m.resolve_room("kitchen", &Point3::new(1.0, 0.5, 1.5)).unwrap();
        assert!(k != a && k != b);
    }

    #[test]
    fn state_round_trips_through_json() {
        let mut s = MapperState::default();
        s.chunks_done.insert(3);
        s.last_room = Some(RoomId(1));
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
