//! The incremental engine: one call per chunk, reading like the method.
//!
//! ```text
//! process_chunk(chunk 2D graph, chunk frames):
//!   room   <- the chunk's room type, told apart from other rooms of that type by where the camera is
//!   for each chunk object:
//!     masks  <- ground every view (box + depth layer | VLM mask | instance ids)
//!     cloud  <- lift the masks to the world, voxelize, keep the largest cluster, drop outliers
//!     match  <- the graph object it overlaps in 3D with a compatible label, if any
//!     merge into the match, or insert as a new object; hang it under its room
//!   add the chunk's relations between the global objects; compute distances; check geometry
//!   merge duplicates that became evident; refresh room extents and adjacency
//! ```

use std::collections::{BTreeMap, BTreeSet};
use std::time::Instant;

use serde::{Deserialize, Serialize};
use zing3d_datasets::Frame;
use zing3d_geometry::nalgebra::{Point3, Vector3};
use zing3d_geometry::{Aabb, KdTree, PointCloud, Pose, WorldUp};
use zing3d_graph::{CheckStatus, ObjectId, ObjectNode, Observation, RoomId, RoomNode, SceneGraph};
use zing3d_vlm::{ChunkGraph, ChunkObject};

use crate::config::{AssociationConfig, MappingConfig};
use crate::error::{MappingError, Result};
use crate::grounding::{Grounder, Grounding, grounder};
use crate::lift::{LiftedView, lift};
use crate::relations::{PredicateKind, check_predicate};
use crate::semantics::{HeadNounSimilarity, LabelSimilarity};

/// The format name of a saved [`MapperState`].
pub const MAPPER_STATE_FORMAT: &str = "zing3d-mapper-state";
/// The version of a saved [`MapperState`].
pub const MAPPER_STATE_VERSION: u32 = 1;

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
}

/// Evidence for an object's centroid: each chunk that saw it contributes its own robust centroid
/// (support-weighted geometric median of the chunk's cloud), weighted by the pixels that supported it.
/// Surfaces seen often and closely count more than a sliver seen once, as in the paper's average of all
/// masked points, while each chunk's median resists its mask bleed.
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
        }
    }
}

/// Seconds spent in each stage of one chunk.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct StageTimings {
    /// Grounding every view.
    pub grounding_s: f64,
    /// Back-projection and cleaning.
    pub lifting_s: f64,
    /// Association, merging and the duplicate pass.
    pub merging_s: f64,
    /// Relations: distances and checks.
    pub relations_s: f64,
    /// Rooms.
    pub rooms_s: f64,
}

impl StageTimings {
    /// Sum of the stages, seconds.
    pub fn total_s(&self) -> f64 {
        self.grounding_s + self.lifting_s + self.merging_s + self.relations_s + self.rooms_s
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
    /// Duplicates merged by the periodic pass.
    pub duplicates_merged: usize,
    /// Relations added (support increments).
    pub relations_added: usize,
    /// Chunk object id -> graph object id.
    pub assignments: BTreeMap<u32, u32>,
    /// Per-stage time.
    pub timings: StageTimings,
    /// What was dropped or doubtful, one line each.
    pub warnings: Vec<String>,
}

/// The incremental 3D scene-graph engine.
pub struct Mapper {
    graph: SceneGraph,
    config: MappingConfig,
    state: MapperState,
    grounder: Box<dyn Grounder>,
    similarity: Box<dyn LabelSimilarity>,
}

impl std::fmt::Debug for Mapper {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Mapper")
            .field("objects", &self.graph.num_objects())
            .field("rooms", &self.graph.num_rooms())
            .field("grounder", &self.grounder.name())
            .field("state", &self.state)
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
        Ok(Self { graph, config, state, grounder, similarity: Box::new(HeadNounSimilarity) })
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

    /// Records a chunk that could not be applied (its VLM call failed), so a resumed run skips it too.
    pub fn skip_chunk(&mut self, chunk_index: usize) {
        self.state.chunks_done.insert(chunk_index);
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
        let up = self.graph.config().world_up;
        let viewpoint = frames[frames.len() / 2].world_from_camera;

        // Room of the chunk, from where the camera was.
        let t = Instant::now();
        let cameras: Vec<Point3<f64>> =
            frames.iter().map(|f| Point3::from(f.world_from_camera.translation.vector)).collect();
        let camera_mean =
            Point3::from(cameras.iter().map(|p| p.coords).sum::<Vector3<f64>>() / cameras.len() as f64);
        let chunk_room = self.resolve_room(&chunk.room_type, &camera_mean);
        self.grow_room(chunk_room, &cameras);
        if let Some(last) = self.state.last_room
            && last != chunk_room
        {
            self.graph.add_room_adjacency(last, chunk_room)?;
        }
        report.timings.rooms_s += t.elapsed().as_secs_f64();

        // Ground, lift, associate each object.
        let mut touched: BTreeSet<ObjectId> = BTreeSet::new();
        let mut assigned: BTreeMap<u32, ObjectId> = BTreeMap::new();
        for object in &chunk.objects {
            let t = Instant::now();
            let groundings = self.ground_object(object, frames, &mut report.warnings, ci);
            report.timings.grounding_s += t.elapsed().as_secs_f64();
            if groundings.is_empty() {
                report.warnings.push(format!(
                    "chunk {ci} object {} ({}): no view could be grounded",
                    object.id, object.label
                ));
                continue;
            }
            let t = Instant::now();
            let views: Vec<LiftedView<'_>> =
                groundings.iter().map(|(i, g)| LiftedView { frame: &frames[*i], grounding: g }).collect();
            let lifted = lift(&views, &self.config.lift, self.config.depth_layer.pixel_stride)?;
            report.timings.lifting_s += t.elapsed().as_secs_f64();
            if lifted.cloud.len() < self.config.lift.min_points {
                report.warnings.push(format!(
                    "chunk {ci} object {} ({}): {} points after cleaning, fewer than {}: dropped",
                    object.id,
                    object.label,
                    lifted.cloud.len(),
                    self.config.lift.min_points
                ));
                continue;
            }
            let t = Instant::now();
            let evidence = zing3d_geometry::weighted_robust_centroid(&lifted.cloud.points, &lifted.support)
                .map(|c| {
                    let w: f64 = lifted.support.iter().map(|&s| f64::from(s)).sum();
                    CentroidEvidence { weight: w, weighted_sum: [c.x * w, c.y * w, c.z * w] }
                });
            let Some(mut node) = ObjectNode::from_cloud(&object.label, lifted.cloud, up) else {
                report.warnings.push(format!("chunk {ci} object {}: no finite points", object.id));
                continue;
            };
            node.category = object.category.clone();
            node.descriptions.push(object.description.clone());
            node.sources.insert(zing3d_graph::ChunkSource { chunk: ci as u32, chunk_object: object.id });
            node.confidence = 1.0 - (-(groundings.len() as f64) / 3.0).exp();
            for ((i, g), n) in groundings.iter().zip(&lifted.view_points) {
                let view = object.views.iter().find(|v| v.frame == *i);
                let b = view.map(|v| v.box_px);
                node.observations.push(Observation {
                    chunk: ci as u32,
                    frame_index: frames[*i].index as u32,
                    frame_name: frames[*i].name.clone(),
                    bbox_px: b.map_or([0.0; 4], |b| {
                        [b.x_min as f32, b.y_min as f32, b.x_max as f32, b.y_max as f32]
                    }),
                    mask_pixels: g.pixels as u32,
                    num_points: *n as u32,
                });
            }
            let id = match self.find_match(&node, &self.config.association, 0.0) {
                Some(existing) => {
                    let new_id = self.graph.insert_object(node);
                    self.graph.merge_objects(existing, new_id)?;
                    report.objects_matched += 1;
                    existing
                }
                None => {
                    report.objects_new += 1;
                    self.graph.insert_object(node)
                }
            };
            if let Some(e) = evidence {
                self.state.centroid_evidence.entry(id).or_default().add(&e);
            }
            self.apply_centroid(id)?;
            report.objects_lifted += 1;
            assigned.insert(object.id, id);
            touched.insert(id);
            report.timings.merging_s += t.elapsed().as_secs_f64();

            let t = Instant::now();
            let room_type =
                if object.room_type.trim().is_empty() { &chunk.room_type } else { &object.room_type };
            let room = if normalize_room_type(room_type) == normalize_room_type(&chunk.room_type) {
                chunk_room
            } else {
                let c = self.graph.object(id).map(|o| o.centroid()).unwrap_or(camera_mean);
                self.resolve_room(room_type, &c)
            };
            self.graph.set_object_room(id, Some(room))?;
            report.timings.rooms_s += t.elapsed().as_secs_f64();
        }

        // Relations between the chunk's global objects.
        let t = Instant::now();
        let mut stated: BTreeSet<(ObjectId, ObjectId, String)> = BTreeSet::new();
        for r in &chunk.relations {
            let (Some(&s), Some(&o)) = (assigned.get(&r.subject), assigned.get(&r.object)) else { continue };
            if s == o {
                report.warnings.push(format!(
                    "chunk {ci}: relation {} {} {} joins one merged object: dropped",
                    r.subject, r.predicate, r.object
                ));
                continue;
            }
            self.graph.add_relation(s, &r.predicate, o, 1)?;
            stated.insert((s, o, zing3d_graph::normalize_predicate(&r.predicate)));
            report.relations_added += 1;
        }
        report.timings.relations_s += t.elapsed().as_secs_f64();

        // Duplicates that only became evident now.
        let t = Instant::now();
        let merged = self.dedupe(&touched)?;
        report.duplicates_merged = merged.len();
        for (keep, gone) in &merged {
            touched.remove(gone);
            touched.insert(*keep);
            for v in assigned.values_mut() {
                if v == gone {
                    *v = *keep;
                }
            }
            stated = stated
                .into_iter()
                .filter_map(|(a, b, p)| {
                    let a = if a == *gone { *keep } else { a };
                    let b = if b == *gone { *keep } else { b };
                    (a != b).then_some((a, b, p))
                })
                .collect();
        }
        report.timings.merging_s += t.elapsed().as_secs_f64();

        let t = Instant::now();
        self.check_relations(&touched, &stated, &viewpoint, &up)?;
        report.timings.relations_s += t.elapsed().as_secs_f64();

        let t = Instant::now();
        let rooms: BTreeSet<RoomId> =
            touched.iter().filter_map(|id| self.graph.object(*id).and_then(|o| o.room())).collect();
        for room in rooms {
            self.grow_room_with_objects(room);
        }
        report.timings.rooms_s += t.elapsed().as_secs_f64();

        report.assignments = assigned.iter().map(|(k, v)| (*k, v.0)).collect();
        self.state.last_room = Some(chunk_room);
        self.state.chunks_done.insert(ci);
        Ok(report)
    }

    /// Sets an object's centroid from its evidence (its boxes stay as fitted to its cloud).
    fn apply_centroid(&mut self, id: ObjectId) -> Result<()> {
        let Some(c) = self.state.centroid_evidence.get(&id).and_then(CentroidEvidence::centroid) else {
            return Ok(());
        };
        let Some(o) = self.graph.object(id) else { return Ok(()) };
        let mut geometry = *o.geometry();
        if (geometry.centroid - c).norm() > 0.0 {
            geometry.centroid = c;
            self.graph.set_object_geometry(id, geometry)?;
        }
        Ok(())
    }

    fn ground_object(
        &self,
        object: &ChunkObject,
        frames: &[Frame],
        warnings: &mut Vec<String>,
        ci: usize,
    ) -> Vec<(usize, Grounding)> {
        let mut out = Vec::new();
        for view in &object.views {
            let Some(frame) = frames.get(view.frame) else {
                warnings.push(format!(
                    "chunk {ci} object {}: view of frame {} outside the chunk",
                    object.id, view.frame
                ));
                continue;
            };
            if let Some(g) = self.grounder.ground(frame, view) {
                out.push((view.frame, g));
            }
        }
        out
    }

    /// The best existing object that `node` is the same physical object as, if any.
    fn find_match(&self, node: &ObjectNode, cfg: &AssociationConfig, extra: f64) -> Option<ObjectId> {
        let mut best: Option<(f64, ObjectId)> = None;
        for cand in self.graph.objects_near(node.bbox(), cfg.search_margin_m) {
            let Some(other) = self.graph.object(cand) else { continue };
            // The VLM already told apart the objects of one chunk: never merge two of them.
            if other.sources.iter().any(|s| node.sources.iter().any(|n| n.chunk == s.chunk)) {
                continue;
            }
            let sem = self.label_similarity(node, other);
            if sem < cfg.min_label {
                continue;
            }
            let (points, boxes) = overlap(node, other, cfg, self.graph.config().voxel_size_m);
            let geom = points.max(0.9 * boxes);
            let accept = (sem >= cfg.strong_label && geom >= cfg.strong_label_overlap + extra)
                || (sem >= cfg.weak_label && geom >= cfg.weak_label_overlap + extra)
                || points >= cfg.point_overlap_alone + extra;
            if accept {
                let score = geom + sem;
                if best.is_none_or(|(s, _)| score > s) {
                    best = Some((score, cand));
                }
            }
        }
        best.map(|(_, id)| id)
    }

    fn label_similarity(&self, a: &ObjectNode, b: &ObjectNode) -> f64 {
        let top = |n: &ObjectNode| {
            let mut v: Vec<(&str, u32)> = n.label_votes().iter().collect();
            v.sort_by(|x, y| y.1.cmp(&x.1).then(x.0.cmp(y.0)));
            v.into_iter().take(3).map(|(l, _)| l.to_string()).collect::<Vec<_>>()
        };
        let (la, lb) = (top(a), top(b));
        let mut best = self.similarity.similarity(a.label(), b.label());
        for x in &la {
            for y in &lb {
                best = best.max(self.similarity.similarity(x, y));
            }
        }
        let informative = |c: &str| !c.is_empty() && c != "other";
        if informative(&a.category) && informative(&b.category) && a.category != b.category {
            best *= 0.7;
        }
        best
    }

    /// Merges pairs among `ids` and their neighbours that are now clearly one object. Returns
    /// (kept, absorbed) pairs.
    fn dedupe(&mut self, ids: &BTreeSet<ObjectId>) -> Result<Vec<(ObjectId, ObjectId)>> {
        let mut merged = Vec::new();
        let mut queue: Vec<ObjectId> = ids.iter().copied().collect();
        while let Some(id) = queue.pop() {
            let Some(node) = self.graph.object(id) else { continue };
            let cfg = self.config.association;
            let Some(other) = self.find_match(node, &cfg, cfg.dedupe_extra_overlap) else {
                continue;
            };
            let (keep, gone) = if other < id { (other, id) } else { (id, other) };
            self.graph.merge_objects(keep, gone)?;
            if let Some(e) = self.state.centroid_evidence.remove(&gone) {
                self.state.centroid_evidence.entry(keep).or_default().add(&e);
            }
            self.apply_centroid(keep)?;
            merged.push((keep, gone));
            queue.retain(|x| *x != gone);
            queue.push(keep);
        }
        Ok(merged)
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
    fn resolve_room(&mut self, room_type: &str, position: &Point3<f64>) -> RoomId {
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
            Some((d, id)) if d <= self.config.rooms.join_distance_m => id,
            _ => self.graph.insert_room(RoomNode::new(&t).with_instance(same_type + 1)),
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

/// Lower-case, single-spaced room type; empty becomes "unknown".
pub fn normalize_room_type(room_type: &str) -> String {
    let t = room_type.split_whitespace().collect::<Vec<_>>().join(" ").to_lowercase();
    if t.is_empty() { "unknown".into() } else { t }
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
        assert_eq!(m.find_match(&other, &m.config.association, 0.0), None);
        // The same chair seen again (shifted 1 cm by pose noise) is found.
        let again = node("chair", shell([0.01, 0.0, 0.0], [0.51, 0.5, 0.9], all), 1);
        assert_eq!(m.find_match(&again, &m.config.association, 0.0), Some(ObjectId(0)));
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
        assert_eq!(m.find_match(&back, &m.config.association, 0.0), Some(ObjectId(0)));
        // A lamp standing in the sofa's box region is not merged into it.
        let lamp = node("floor lamp", shell([1.8, 0.7, 0.0], [1.95, 0.85, 0.8], [true; 5]), 1);
        assert_eq!(m.find_match(&lamp, &m.config.association, 0.0), None);
    }

    #[test]
    fn objects_of_one_chunk_are_never_merged() {
        let all = [true; 5];
        let m = mapper_with(node("chair", shell([0.0, 0.0, 0.0], [0.5, 0.5, 0.9], all), 3));
        let same_chunk = node("chair", shell([0.0, 0.0, 0.0], [0.5, 0.5, 0.9], all), 3);
        assert_eq!(m.find_match(&same_chunk, &m.config.association, 0.0), None);
    }

    #[test]
    fn rooms_of_one_type_are_told_apart_in_space() {
        let mut m =
            Mapper::new(SceneGraph::new(GraphConfig::default()).unwrap(), MappingConfig::default()).unwrap();
        let a = m.resolve_room("Bedroom", &Point3::new(0.0, 0.0, 1.5));
        m.grow_room(a, &[Point3::new(0.0, 0.0, 1.5), Point3::new(2.0, 1.0, 1.5)]);
        // Inside the first bedroom's extent, or just beside it: the same room.
        assert_eq!(m.resolve_room("bedroom", &Point3::new(1.0, 0.5, 1.5)), a);
        assert_eq!(m.resolve_room("bedroom ", &Point3::new(3.0, 1.0, 1.5)), a);
        // Ten metres away: a second bedroom; a kitchen is its own room.
        let b = m.resolve_room("bedroom", &Point3::new(12.0, 0.0, 1.5));
        assert_ne!(a, b);
        assert_eq!(m.graph.room(b).unwrap().name(), "bedroom #2");
        let k = m.resolve_room("kitchen", &Point3::new(1.0, 0.5, 1.5));
        assert!(k != a && k != b);
        assert_eq!(normalize_room_type("  Living   Room "), "living room");
        assert_eq!(normalize_room_type(""), "unknown");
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
        let mut bad = MapperState::default();
        bad.version = 99;
        assert!(
            Mapper::resume(SceneGraph::new(GraphConfig::default()).unwrap(), bad, MappingConfig::default())
                .is_err()
        );
    }
}
