//! Object nodes: what one physical object looks like, where it is, and the evidence behind it.

use std::collections::{BTreeMap, BTreeSet};
use zing3d_vocab::head_noun;

use nalgebra::Point3;
use serde::{Deserialize, Serialize};
use zing3d_geometry::{Aabb, GravityBox, PointCloud, WorldUp, robust_centroid, voxel_downsample_capped};

use crate::config::GraphConfig;
use crate::ids::{ObjectId, RoomId};

/// Votes for an object's label: every label seen, with how many times.
///
/// The winner is the label with the most votes; ties go to the lexicographically smallest label, so the
/// result does not depend on the order votes arrived in.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct LabelVotes {
    counts: BTreeMap<String, u32>,
}

impl LabelVotes {
    /// No votes.
    pub fn new() -> Self {
        Self::default()
    }

    /// Adds `count` votes for `label` (trimmed; empty labels and zero counts are ignored).
    pub fn add(&mut self, label: &str, count: u32) {
        let label = label.trim();
        if label.is_empty() || count == 0 {
            return;
        }
        let c = self.counts.entry(label.to_owned()).or_insert(0);
        *c = c.saturating_add(count);
    }

    /// Adds every vote of `other`.
    pub fn merge(&mut self, other: &LabelVotes) {
        for (label, &count) in &other.counts {
            self.add(label, count);
        }
    }

    /// Votes for `label` (0 if never seen).
    pub fn count(&self, label: &str) -> u32 {
        self.counts.get(label.trim()).copied().unwrap_or(0)
    }

    /// The winning label, `None` when there are no votes: the kind (head noun, "chair" for "oak
    /// dining chair") with the most votes, then its most voted label. So {"dining chair", "oak dining
    /// chair", "chair", "table" x2} is a chair: three observations called it a chair. Ties keep the
    /// smallest kind, then the smallest label.
    pub fn winner(&self) -> Option<&str> {
        let (labels, _) = self.winning_kind()?;
        let mut best: Option<(&str, u32)> = None;
        // Labels come in ascending order; a strictly greater count is needed to replace, so ties
        // keep the smallest label.
        for (label, count) in labels {
            if best.is_none_or(|(_, c)| count > c) {
                best = Some((label, count));
            }
        }
        best.map(|(l, _)| l)
    }

    /// Share of the votes for the winning kind (1 when there are none): how much the observations
    /// agree on what the object is.
    pub fn agreement(&self) -> f64 {
        let Some((_, agreeing)) = self.winning_kind() else { return 1.0 };
        let total: u64 = self.counts.values().map(|&c| u64::from(c)).sum();
        agreeing as f64 / total.max(1) as f64
    }

    /// The kind (head noun) with the most votes, ties the smallest: its labels with their votes, in
    /// label order, and its votes.
    fn winning_kind(&self) -> Option<(Vec<(&str, u32)>, u64)> {
        // Per kind: its votes and its labels with theirs.
        type Kind<'a> = (u64, Vec<(&'a str, u32)>);
        let mut kinds: BTreeMap<String, Kind<'_>> = BTreeMap::new();
        for (label, &count) in &self.counts {
            let kind = kinds.entry(head_noun(label)).or_default();
            kind.0 += u64::from(count);
            kind.1.push((label, count));
        }
        let mut best: Option<Kind<'_>> = None;
        for (votes, labels) in kinds.into_values() {
            if best.as_ref().is_none_or(|(v, _)| votes > *v) {
                best = Some((votes, labels));
            }
        }
        best.map(|(votes, labels)| (labels, votes))
    }

    /// `(label, votes)` in label order.
    pub fn iter(&self) -> impl Iterator<Item = (&str, u32)> {
        self.counts.iter().map(|(l, &c)| (l.as_str(), c))
    }

    /// Number of distinct labels.
    pub fn len(&self) -> usize {
        self.counts.len()
    }

    /// Whether there are no votes.
    pub fn is_empty(&self) -> bool {
        self.counts.is_empty()
    }
}

/// One chunk-level object that was merged into a graph object: `(chunk index, object id within the
/// chunk)`. Chunks are numbered from 0. Serialized as a two-element array.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize)]
#[serde(from = "(u32, u32)", into = "(u32, u32)")]
pub struct ChunkSource {
    /// Index of the chunk, from 0.
    pub chunk: u32,
    /// The object's id inside that chunk's 2D scene graph.
    pub chunk_object: u32,
}

impl From<(u32, u32)> for ChunkSource {
    fn from((chunk, chunk_object): (u32, u32)) -> Self {
        Self { chunk, chunk_object }
    }
}

impl From<ChunkSource> for (u32, u32) {
    fn from(s: ChunkSource) -> Self {
        (s.chunk, s.chunk_object)
    }
}

/// One sighting of an object in one frame.
#[derive(Debug, Clone, PartialEq)]
pub struct Observation {
    /// Index of the chunk the frame belongs to, from 0.
    pub chunk: u32,
    /// Index of the frame in the sequence.
    pub frame_index: u32,
    /// The frame's name (file stem or timestamp), as the dataset reader gave it.
    pub frame_name: String,
    /// 2D box `[x0, y0, x1, y1]` in pixels of the colour frame, edge coordinates as `PixelBox`
    /// (`x0 = 0` is the left edge of the first column, `x1 = width` the right edge of the last).
    pub bbox_px: [f32; 4],
    /// Pixels in the object's mask (the box area when there was no mask).
    pub mask_pixels: u32,
    /// 3D points back-projected from the mask.
    pub num_points: u32,
}

impl Observation {
    fn sort_key(&self) -> (u32, u32, &str) {
        (self.chunk, self.frame_index, &self.frame_name)
    }
}

/// When an object was seen: the visit (the sequence of a build, 1 for the first; a build continuing
/// a graph with `--from` is the next visit) and the frame, with its timestamp where the dataset has
/// one.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Sighting {
    /// The visit, from 1.
    pub visit: u32,
    /// The frame's index in its dataset.
    pub frame_index: u32,
    /// The frame's timestamp, seconds, where the dataset has one.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub timestamp_s: Option<f64>,
}

impl Sighting {
    /// Order in time: visit, then frame.
    fn key(&self) -> (u32, u32) {
        (self.visit, self.frame_index)
    }
}

/// Where an object is: the summary geometry of its cloud.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ObjectGeometry {
    /// Centroid in world coordinates, metres (a robust one: the geometric median of the cloud).
    pub centroid: Point3<f64>,
    /// Axis-aligned bounds in the world, metres.
    pub bbox: Aabb,
    /// Gravity-aligned box, when one could be fitted.
    pub gravity_box: Option<GravityBox>,
}

impl ObjectGeometry {
    /// Geometry of a cloud: robust centroid, tight box and gravity box; `None` when it has no finite point.
    pub fn from_cloud(cloud: &PointCloud, up: WorldUp) -> Option<Self> {
        Some(Self {
            centroid: robust_centroid(&cloud.points)?,
            bbox: Aabb::from_points(&cloud.points)?,
            gravity_box: GravityBox::fit(&cloud.points, up),
        })
    }

    /// Geometry of a box with no points: centred on it, with no gravity box.
    pub fn from_aabb(bbox: Aabb) -> Self {
        Self { centroid: bbox.center(), bbox, gravity_box: None }
    }

    /// Geometry of two objects at least one of which has no points: the union of the boxes, the centroid
    /// at its centre, a gravity box refitted to both boxes' corners (when either had one).
    pub fn union(&self, other: &Self, up: WorldUp) -> Self {
        let bbox = self.bbox.union(&other.bbox);
        let corners = |g: &Self| -> Vec<Point3<f32>> {
            match g.gravity_box {
                Some(gb) => gb.corners().iter().map(|p| p.cast::<f32>()).collect(),
                None => g.bbox.corners().iter().map(|p| p.cast::<f32>()).collect(),
            }
        };
        let mut pts = corners(self);
        pts.extend(corners(other));
        let gravity_box = if self.gravity_box.is_some() || other.gravity_box.is_some() {
            GravityBox::fit(&pts, up)
        } else {
            None
        };
        Self { centroid: bbox.center(), bbox, gravity_box }
    }
}

/// An object node.
///
/// Label, geometry and room are private so the graph can keep its derived state (label winner, spatial
/// index, room membership) consistent: change them with [`ObjectNode::vote_label`],
/// [`crate::SceneGraph::update_object_geometry`] and [`crate::SceneGraph::set_object_room`]. The other
/// fields are plain data.
#[derive(Debug, Clone, PartialEq)]
pub struct ObjectNode {
    label: String,
    label_votes: LabelVotes,
    /// Coarse category (e.g. "furniture"), empty when unknown.
    pub category: String,
    /// Distinct free-text descriptions, first seen first; at most `GraphConfig::max_descriptions` after an
    /// insert or merge.
    pub descriptions: Vec<String>,
    pub(crate) room: Option<RoomId>,
    pub(crate) geometry: ObjectGeometry,
    pub(crate) cloud: PointCloud,
    /// Sightings, sorted by (chunk, frame index, frame name); at most `GraphConfig::max_observations`
    /// (the latest) after an insert or merge.
    pub observations: Vec<Observation>,
    /// The chunk-level objects merged into this one.
    pub sources: BTreeSet<ChunkSource>,
    /// Confidence that the object exists as described, in `[0, 1]` (clamped on insert and merge).
    pub confidence: f64,
    /// Its earliest sighting ([`ObjectNode::note_seen`]; kept over merges and the observation cap).
    pub first_seen: Option<Sighting>,
    /// Its latest sighting.
    pub last_seen: Option<Sighting>,
    /// Set when later views saw through where it was (evidence of absence): the view that decided
    /// it. It stays in the graph with its history; seen again in place, it is present again (`None`).
    pub removed: Option<Sighting>,
    /// The node of the same object at its earlier place, when it was found to have moved here
    /// ([`crate::SceneGraph::link_move`]); that node is removed and points back with `moved_to`.
    pub moved_from: Option<ObjectId>,
    /// The node of the same object at its new place, when it moved away.
    pub moved_to: Option<ObjectId>,
    /// Set when it appeared between visits: where it stands an earlier visit saw free floor. The
    /// sighting that decided it.
    pub added: Option<Sighting>,
}

/// Views over which confidence grows ([`ObjectNode::evidence_confidence`]).
const CONFIDENCE_VIEWS: f64 = 3.0;
/// Views an independent chunk counts as.
const CHUNK_VIEWS: f64 = 3.0;

impl ObjectNode {
    /// Counts a sighting: it becomes the first or the last one when earlier or later (by visit,
    /// then frame) than those held.
    pub fn note_seen(&mut self, s: Sighting) {
        if self.first_seen.is_none_or(|f| s.key() < f.key()) {
            self.first_seen = Some(s);
        }
        if self.last_seen.is_none_or(|l| s.key() > l.key()) {
            self.last_seen = Some(s);
        }
    }

    /// Distinct chunks whose objects were merged into this one.
    pub fn num_chunks(&self) -> usize {
        let mut chunks: Vec<u32> = self.sources.iter().map(|s| s.chunk).collect();
        chunks.dedup(); // sources are sorted by chunk first
        chunks.len()
    }

    /// A node with one vote for `label` and the given geometry, no cloud, confidence 1.
    pub fn new(label: &str, geometry: ObjectGeometry) -> Self {
        let mut label_votes = LabelVotes::new();
        label_votes.add(label, 1);
        Self {
            label: label_votes.winner().unwrap_or_default().to_owned(),
            label_votes,
            category: String::new(),
            descriptions: Vec::new(),
            room: None,
            geometry,
            cloud: PointCloud::new(),
            observations: Vec::new(),
            sources: BTreeSet::new(),
            confidence: 1.0,
            first_seen: None,
            last_seen: None,
            removed: None,
            moved_from: None,
            moved_to: None,
            added: None,
        }
    }

    /// A node whose geometry is computed from `cloud`; `None` when the cloud has no finite point.
    pub fn from_cloud(label: &str, cloud: PointCloud, up: WorldUp) -> Option<Self> {
        let geometry = ObjectGeometry::from_cloud(&cloud, up)?;
        Some(Self::new(label, geometry).with_cloud(cloud))
    }

    /// Sets the cloud (builder style); the geometry is left as it is.
    pub fn with_cloud(mut self, cloud: PointCloud) -> Self {
        self.cloud = cloud;
        self
    }

    /// Sets the category (builder style).
    pub fn with_category(mut self, category: &str) -> Self {
        category.clone_into(&mut self.category);
        self
    }

    /// Adds a description (builder style).
    pub fn with_description(mut self, description: &str) -> Self {
        self.descriptions.push(description.to_owned());
        self
    }

    /// Adds a source (builder style).
    pub fn with_source(mut self, chunk: u32, chunk_object: u32) -> Self {
        self.sources.insert(ChunkSource { chunk, chunk_object });
        self
    }

    /// Adds an observation (builder style).
    pub fn with_observation(mut self, observation: Observation) -> Self {
        self.observations.push(observation);
        self
    }

    /// Confidence from the evidence, in `[0, 1]`: `agreement * (1 - exp(-(views + 3 (chunks - 1)) /
    /// 3))`, with `views` the observations, `chunks` the distinct chunks among the sources (each
    /// chunk after the first counts as three views: an independent look) and `agreement` the share
    /// of label votes for the winning kind ([`LabelVotes::agreement`]). One view gives 0.28, a whole
    /// chunk of ten 0.96, a label the observations disagree on 2:1 two thirds of that.
    pub fn evidence_confidence(&self) -> f64 {
        let chunks: BTreeSet<u32> = self.sources.iter().map(|s| s.chunk).collect();
        let looks = self.observations.len() as f64 + CHUNK_VIEWS * (chunks.len().max(1) - 1) as f64;
        self.label_votes.agreement() * (1.0 - (-looks / CONFIDENCE_VIEWS).exp())
    }

    /// Sets the confidence (builder style).
    pub fn with_confidence(mut self, confidence: f64) -> Self {
        self.confidence = confidence;
        self
    }

    /// The current label: the winner of [`ObjectNode::label_votes`] (empty if there are none).
    pub fn label(&self) -> &str {
        &self.label
    }

    /// Every label seen, with its votes.
    pub fn label_votes(&self) -> &LabelVotes {
        &self.label_votes
    }

    /// Adds `count` votes for `label` and updates the winner.
    pub fn vote_label(&mut self, label: &str, count: u32) {
        self.label_votes.add(label, count);
        self.refresh_label();
    }

    pub(crate) fn set_label_votes(&mut self, votes: LabelVotes) {
        self.label_votes = votes;
        self.refresh_label();
    }

    fn refresh_label(&mut self) {
        self.label = self.label_votes.winner().unwrap_or_default().to_owned();
    }

    /// The room the object is in.
    pub fn room(&self) -> Option<RoomId> {
        self.room
    }

    /// Centroid, world metres.
    pub fn centroid(&self) -> Point3<f64> {
        self.geometry.centroid
    }

    /// Axis-aligned box, world metres.
    pub fn bbox(&self) -> &Aabb {
        &self.geometry.bbox
    }

    /// Gravity-aligned box, if one was fitted.
    pub fn gravity_box(&self) -> Option<&GravityBox> {
        self.geometry.gravity_box.as_ref()
    }

    /// Centroid and boxes together.
    pub fn geometry(&self) -> &ObjectGeometry {
        &self.geometry
    }

    /// The object's voxel-downsampled cloud, world metres (empty when none was given or it was not saved).
    pub fn cloud(&self) -> &PointCloud {
        &self.cloud
    }

    /// The merge policy: what `self` becomes when `gone`, the same physical object, is folded into it
    /// (the graph re-points the edges, see [`crate::SceneGraph::merge_objects`]).
    ///
    /// Label votes add up (the winner is recomputed); descriptions, observations and sources are
    /// unioned and bounded as on insert; confidence is [`ObjectNode::evidence_confidence`] (the
    /// larger of the two for nodes without observations); the category is `self`'s unless
    /// empty. The clouds are unioned, re-voxelized and capped; when both had points the geometry is
    /// recomputed from the union (robust centroid, tight box, gravity box), otherwise the boxes are
    /// unioned ([`ObjectGeometry::union`]). The room is left to the graph.
    pub(crate) fn absorb(&mut self, gone: &ObjectNode, config: &GraphConfig) {
        let up = config.world_up;
        let mut votes = self.label_votes().clone();
        votes.merge(gone.label_votes());
        self.set_label_votes(votes);
        if self.category.trim().is_empty() {
            self.category.clone_from(&gone.category);
        }
        self.descriptions.extend(gone.descriptions.iter().cloned());
        self.observations.extend(gone.observations.iter().cloned());
        for s in [gone.first_seen, gone.last_seen].into_iter().flatten() {
            self.note_seen(s);
        }
        // Appeared in a visit only if no part of it was seen before, and not moved here.
        self.added = self
            .added
            .or(gone.added)
            .filter(|a| self.moved_from.is_none() && self.first_seen.is_none_or(|f| f.visit >= a.visit));
        self.sources.extend(gone.sources.iter().copied());
        self.confidence = if self.observations.is_empty() {
            self.confidence.max(gone.confidence)
        } else {
            self.evidence_confidence()
        };
        let both_had_points = !self.cloud.is_empty() && !gone.cloud.is_empty();
        let mut cloud = std::mem::take(&mut self.cloud);
        cloud.extend(&gone.cloud);
        self.cloud = voxel_downsample_capped(&cloud, config.voxel_size_m, config.max_points_per_object);
        self.geometry = match both_had_points.then(|| ObjectGeometry::from_cloud(&self.cloud, up)).flatten() {
            Some(g) => g,
            None => self.geometry.union(&gone.geometry, up),
        };
        self.normalize(config.max_descriptions, config.max_observations);
    }

    /// Applies the bounds of `config`-style caps: distinct descriptions (first `max_descriptions`),
    /// observations sorted and deduplicated (latest `max_observations`), confidence clamped to `[0, 1]`.
    pub(crate) fn normalize(&mut self, max_descriptions: usize, max_observations: usize) {
        let mut seen = BTreeSet::new();
        self.descriptions.retain(|d| !d.trim().is_empty() && seen.insert(d.trim().to_owned()));
        self.descriptions.truncate(max_descriptions);
        self.observations.sort_by(|a, b| {
            a.sort_key()
                .cmp(&b.sort_key())
                .then_with(|| a.bbox_px.map(f32::to_bits).cmp(&b.bbox_px.map(f32::to_bits)))
        });
        self.observations.dedup();
        if self.observations.len() > max_observations {
            let excess = self.observations.len() - max_observations;
            self.observations.drain(..excess);
        }
        if !self.confidence.is_nan() {
            self.confidence = self.confidence.clamp(0.0, 1.0);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn label_winner_is_deterministic() {
        let mut v = LabelVotes::new();
        assert_eq!(v.winner(), None);
        v.add("sofa", 2);
        v.add("couch", 2);
        assert_eq!(v.winner(), Some("couch"), "ties go to the smallest label");
        v.add(" sofa ", 1);
        assert_eq!(v.winner(), Some("sofa"));
        assert_eq!(v.count("sofa"), 3);
        v.add("", 5);
        v.add("chair", 0);
        assert_eq!(v.len(), 2);
    }

    #[test]
    fn the_kind_most_observations_name_wins_and_sets_the_agreement() {
        let mut v = LabelVotes::new();
        v.add("table", 2);
        v.add("dining chair", 1);
        v.add("oak dining chair", 1);
        v.add("chair", 1);
        // Three observations named a chair, two a table; the chair's label is its most voted one
        // (a tie here, so the smallest).
        assert_eq!(v.winner(), Some("chair"));
        assert!((v.agreement() - 0.6).abs() < 1e-12, "{}", v.agreement());
        v.add("oak dining chair", 1);
        assert_eq!(v.winner(), Some("oak dining chair"));
        assert_eq!(LabelVotes::new().agreement(), 1.0);
    }

    #[test]
    fn confidence_grows_with_views_and_chunks_and_falls_with_disagreement() {
        let obs = |chunk: u32, frame: u32| Observation {
            chunk,
            frame_index: frame,
            frame_name: format!("f{frame}"),
            bbox_px: [0.0; 4],
            mask_pixels: 10,
            num_points: 10,
        };
        let mut n =
            ObjectNode::new("mug", ObjectGeometry::from_aabb(Aabb::new(Point3::origin(), Point3::origin())));
        n.observations.push(obs(0, 1));
        n.sources.insert(ChunkSource { chunk: 0, chunk_object: 1 });
        let once = n.evidence_confidence();
        assert!((once - (1.0 - (-1.0f64 / 3.0).exp())).abs() < 1e-12, "{once}");
        n.observations.extend((2..10).map(|f| obs(0, f)));
        let chunk = n.evidence_confidence();
        n.sources.insert(ChunkSource { chunk: 4, chunk_object: 2 });
        let two_chunks = n.evidence_confidence();
        assert!(once < chunk && chunk < two_chunks && two_chunks < 1.0, "{once} {chunk} {two_chunks}");
        n.vote_label("cup", 1);
        n.vote_label("bowl", 2);
        let disputed = n.evidence_confidence();
        assert!(disputed < 0.6 * two_chunks, "{disputed}");
    }

    #[test]
    fn normalize_bounds_lists() {
        let obs = |chunk, frame| Observation {
            chunk,
            frame_index: frame,
            frame_name: format!("f{frame}"),
            bbox_px: [0.0, 0.0, 1.0, 1.0],
            mask_pixels: 1,
            num_points: 1,
        };
        let mut n =
            ObjectNode::new("cup", ObjectGeometry::from_aabb(Aabb::new(Point3::origin(), Point3::origin())))
                .with_description("red")
                .with_description("red")
                .with_description("  ")
                .with_description("ceramic")
                .with_description("small")
                .with_observation(obs(1, 5))
                .with_observation(obs(0, 2))
                .with_observation(obs(1, 5))
                .with_observation(obs(0, 1))
                .with_confidence(1.5);
        n.normalize(2, 2);
        assert_eq!(n.descriptions, ["red", "ceramic"]);
        assert_eq!(
            n.observations.iter().map(|o| (o.chunk, o.frame_index)).collect::<Vec<_>>(),
            [(0, 2), (1, 5)]
        );
        assert_eq!(n.confidence, 1.0);
    }
}
