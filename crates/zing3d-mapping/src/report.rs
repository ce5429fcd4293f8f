//! What the engine reports and remembers: the per-chunk [`ChunkReport`] with its stage timings and
//! association records (rendered for `--explain`), the [`MapperState`] saved with checkpoints, and
//! [`ObjectPreview`].

use std::collections::{BTreeMap, BTreeSet};
use std::time::Instant;

use serde::{Deserialize, Serialize};
use zing3d_geometry::PointCloud;
use zing3d_geometry::nalgebra::Point3;
use zing3d_graph::{ObjectId, RoomId};

#[cfg(doc)]
use crate::MappingConfig;
use crate::association::{Evidence, ObjectUncertainty, Rule};
use crate::grounding::Grounding;
use crate::rooms::layout::RoomVotes;
use crate::structure::StructureState;

/// The format name of a saved [`MapperState`].
pub const MAPPER_STATE_FORMAT: &str = "zing3d-mapper-state";
/// The version of a saved [`MapperState`] (2: structure model and position uncertainty).
pub const MAPPER_STATE_VERSION: u32 = 2;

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
    /// Per object seen by one chunk only: later chunks that showed it without confirming it.
    #[serde(default)]
    pub unconfirmed: BTreeMap<ObjectId, u32>,
    /// The votes on room types (objects' and cameras'), for the rooms from the map.
    #[serde(default)]
    pub room_votes: RoomVotes,
    /// Whether the rooms are the floor plan's regions (from the first chunk that had a floor plan).
    #[serde(default)]
    pub rooms_from_map: bool,
    /// The visit the chunks now applied belong to (1 for the first sequence; a build continuing a
    /// graph is the next), recorded on the objects' sightings.
    #[serde(default = "first_visit")]
    pub visit: u32,
    /// Added to the chunk indices of this visit, so that they follow the chunks of earlier visits
    /// (the engine's rules tell chunks apart by index).
    #[serde(default)]
    pub chunk_offset: usize,
    /// Per object, the views that saw through it since a view last saw it in place (absence.rs).
    #[serde(default)]
    pub absent_views: BTreeMap<ObjectId, u32>,
    /// The free floor of the earlier visits (cells of the structure model, gravity frame) where
    /// nothing stood then: a new object standing there appeared between visits. Set by
    /// [`crate::Mapper::next_visit`].
    #[serde(default, skip_serializing_if = "BTreeSet::is_empty")]
    pub free_before: BTreeSet<(i32, i32)>,
    /// Per object, the last visit in which a view saw it in place by depth (absence.rs) or a chunk
    /// associated it.
    #[serde(default)]
    pub in_place_visit: BTreeMap<ObjectId, u32>,
    /// How this visit's views judged the earlier visits' objects (checked once, when there are enough).
    #[serde(default)]
    pub visit_agreement: VisitAgreement,
    /// Objects of an earlier visit seen by one chunk there, that this visit showed in plain sight
    /// without confirming them: marked removed (vanished) until the visit ends, when those not
    /// linked as moved by then are dropped as unconfirmed ([`crate::Mapper::end_visit`]). A
    /// hallucination of that visit and an object taken away since look alike until a like object
    /// turns up elsewhere.
    #[serde(default, skip_serializing_if = "BTreeSet::is_empty")]
    pub vanished_unconfirmed: BTreeSet<ObjectId>,
    /// Objects of an earlier visit that confirmation marked removed (vanished): chunks did not name
    /// them while they were in plain sight. Only a chunk naming one again brings it back; a view
    /// finding its place occupied by depth may see what stood behind it (absence.rs).
    #[serde(default, skip_serializing_if = "BTreeSet::is_empty")]
    pub vanished: BTreeSet<ObjectId>,
}

/// A later visit's judgements of the earlier map's objects (see `Mapper::next_visit`).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct VisitAgreement {
    /// Views that saw an earlier object in place, and chunks that associated one.
    pub in_place: u32,
    /// Views that saw through one.
    pub through: u32,
    /// Whether the check was made (once per visit).
    pub checked: bool,
}

fn first_visit() -> u32 {
    1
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
    pub(crate) fn add(&mut self, other: &CentroidEvidence) {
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

impl MapperState {
    /// Forgets object `id` (merged into another, or dropped): returns its centroid evidence and
    /// uncertainty, for the object it went into.
    pub(crate) fn forget(&mut self, id: ObjectId) -> (Option<CentroidEvidence>, Option<ObjectUncertainty>) {
        self.unconfirmed.remove(&id);
        self.room_votes.objects.remove(&id);
        self.absent_views.remove(&id);
        self.in_place_visit.remove(&id);
        self.vanished_unconfirmed.remove(&id);
        self.vanished.remove(&id);
        (self.centroid_evidence.remove(&id), self.uncertainty.remove(&id))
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
            unconfirmed: BTreeMap::new(),
            room_votes: RoomVotes::default(),
            rooms_from_map: false,
            visit: 1,
            chunk_offset: 0,
            absent_views: BTreeMap::new(),
            free_before: BTreeSet::new(),
            in_place_visit: BTreeMap::new(),
            visit_agreement: VisitAgreement::default(),
            vanished_unconfirmed: BTreeSet::new(),
            vanished: BTreeSet::new(),
        }
    }
}

/// Seconds spent in each stage of one chunk.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct StageTimings {
    /// Updating the floor, ceiling and wall model with the chunk's frames.
    #[serde(default)]
    pub structure_s: f64,
    /// Grounding every view (layer candidates and their choice; with segment grounding, the vote).
    pub grounding_s: f64,
    /// Segment grounding: fusing the chunk's views and segmenting them.
    #[serde(default)]
    pub segments_s: f64,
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
    /// Every stage with its name, in the engine's order, seconds.
    pub fn named(&self) -> [(&'static str, f64); 7] {
        [
            ("structure", self.structure_s),
            ("segments", self.segments_s),
            ("grounding", self.grounding_s),
            ("lifting", self.lifting_s),
            ("merging", self.merging_s),
            ("relations", self.relations_s),
            ("rooms", self.rooms_s),
        ]
    }

    /// Sum of the stages, seconds.
    pub fn total_s(&self) -> f64 {
        self.named().iter().map(|(_, s)| s).sum()
    }
}

/// Runs `f`, adding its wall time to `slot`.
pub(crate) fn timed<T>(slot: &mut f64, f: impl FnOnce() -> T) -> T {
    let t = Instant::now();
    let out = f();
    *slot += t.elapsed().as_secs_f64();
    out
}

/// Which pass made an association decision.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Stage {
    /// A chunk object against the graph.
    #[default]
    Associate,
    /// Two graph objects, re-checked after their geometry grew (healing).
    Heal,
}

impl Stage {
    /// The stage's name, as `--explain` writes it.
    pub fn as_str(self) -> &'static str {
        match self {
            Stage::Associate => "associate",
            Stage::Heal => "heal",
        }
    }
}

/// What became of the object an association decision was about.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Outcome {
    /// Merged into a graph object ([`AssociationRecord::merged_into`]).
    Merged,
    /// Inserted as a new graph object (no candidate was accepted).
    #[default]
    New,
    /// Dropped: grounded on the surface of an object one frame showed apart from it (only when
    /// [`crate::AssociationConfig::drop_same_surface`] is on).
    Dropped,
    /// Healing only: the graph object stays apart from every candidate.
    KeptApart,
}

impl Outcome {
    /// The outcome in words, as `--explain` writes it.
    pub fn as_str(self) -> &'static str {
        match self {
            Outcome::Merged => "merged",
            Outcome::New => "new object",
            Outcome::Dropped => "dropped (mis-grounded)",
            Outcome::KeptApart => "kept apart",
        }
    }
}

/// One association decision and its evidence (recorded when [`MappingConfig::explain`] is set).
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(from = "AssociationRecordStored")]
pub struct AssociationRecord {
    /// Which pass decided.
    pub stage: Stage,
    /// The chunk object, when associating.
    pub chunk_object: Option<u32>,
    /// The graph object, when healing.
    pub object: Option<u32>,
    /// The label of the object being matched.
    pub label: String,
    /// What became of it.
    pub outcome: Outcome,
    /// The graph object it was merged into, if any.
    pub merged_into: Option<u32>,
    /// The candidates that mattered most, with their evidence and verdicts: at most
    /// [`EXPLAIN_MAX_CANDIDATES`] of those considered (see [`AssociationRecord::with_candidates`]), in
    /// the order they were considered.
    pub candidates: Vec<Evidence>,
    /// Candidates considered but not listed (beyond [`EXPLAIN_MAX_CANDIDATES`]).
    #[serde(default, skip_serializing_if = "is_zero")]
    pub candidates_left_out: usize,
}

/// An explain record lists at most this many candidates: without a bound, a chunk of many
/// overlapping objects records every pair (a 300-object chunk gave a 93 MB run report), with it the
/// explanation grows linearly with the objects. The rest are counted
/// ([`AssociationRecord::candidates_left_out`]).
pub const EXPLAIN_MAX_CANDIDATES: usize = 8;

fn is_zero(n: &usize) -> bool {
    *n == 0
}

/// [`AssociationRecord`] as stored: records written before the outcome was a value lack `outcome`
/// (and named the stage in words); theirs is what the old words said.
#[derive(Deserialize)]
struct AssociationRecordStored {
    stage: Stage,
    chunk_object: Option<u32>,
    object: Option<u32>,
    label: String,
    #[serde(default)]
    outcome: Option<Outcome>,
    merged_into: Option<u32>,
    candidates: Vec<Evidence>,
    #[serde(default)]
    candidates_left_out: usize,
}

impl From<AssociationRecordStored> for AssociationRecord {
    fn from(r: AssociationRecordStored) -> Self {
        let outcome = r.outcome.unwrap_or(match (r.merged_into, r.stage) {
            (Some(_), _) => Outcome::Merged,
            (None, Stage::Heal) => Outcome::KeptApart,
            (None, Stage::Associate) if r.candidates.iter().any(|e| e.rule == Rule::SameSurface) => {
                Outcome::Dropped
            }
            (None, Stage::Associate) => Outcome::New,
        });
        Self {
            stage: r.stage,
            chunk_object: r.chunk_object,
            object: r.object,
            label: r.label,
            outcome,
            merged_into: r.merged_into,
            candidates: r.candidates,
            candidates_left_out: r.candidates_left_out,
        }
    }
}

impl AssociationRecord {
    /// The record with the [`EXPLAIN_MAX_CANDIDATES`] candidates that mattered most, the others counted
    /// in [`AssociationRecord::candidates_left_out`]. First the one merged into, then the accepted ones
    /// by score, a mis-grounding (same surface), then the refused ones by label similarity, overlap
    /// and nearness: those nearest to being merged. Listed in the order they were considered.
    #[must_use]
    pub fn with_candidates(mut self, candidates: Vec<Evidence>) -> Self {
        let total = candidates.len();
        let mut ranked: Vec<(usize, Evidence)> = candidates.into_iter().enumerate().collect();
        if total > EXPLAIN_MAX_CANDIDATES {
            let merged_into = self.merged_into;
            ranked.sort_by(|(ia, a), (ib, b)| {
                let key =
                    |e: &Evidence| (Some(e.candidate) == merged_into, e.accepted(), e.rule.mis_grounds());
                key(b)
                    .cmp(&key(a))
                    .then(b.score.total_cmp(&a.score))
                    .then(b.label.total_cmp(&a.label))
                    .then(b.overlap.total_cmp(&a.overlap))
                    .then(a.centroid_distance_m.total_cmp(&b.centroid_distance_m))
                    .then(ia.cmp(ib))
            });
            ranked.truncate(EXPLAIN_MAX_CANDIDATES);
            ranked.sort_by_key(|(i, _)| *i);
        }
        self.candidates = ranked.into_iter().map(|(_, e)| e).collect();
        self.candidates_left_out = total - self.candidates.len();
        self
    }

    /// The decision in words, rendered from [`AssociationRecord::outcome`] and each candidate's
    /// [`crate::Rule`]: one line for the object, one per candidate with the evidence that decided it.
    pub fn describe(&self) -> String {
        use std::fmt::Write as _;
        let who = match (self.chunk_object, self.object) {
            (Some(c), _) => format!("chunk object {c}"),
            (None, Some(o)) => format!("graph object #{o}"),
            (None, None) => "object".into(),
        };
        let mut out = match (self.outcome, self.merged_into) {
            (Outcome::Merged, Some(m)) => {
                format!("{} {who} {:?}: merged into #{m}\n", self.stage.as_str(), self.label)
            }
            (outcome, _) => format!("{} {who} {:?}: {}\n", self.stage.as_str(), self.label, outcome.as_str()),
        };
        for e in &self.candidates {
            let _ = writeln!(
                out,
                "    #{} {:?}: {} {} (label {:.2}, description {:.2}, points {:.2}, boxes {:.2}, gap {:.2} m, \
                 centroids {:.2} m, tolerance {:.2} m{}{})",
                e.candidate,
                e.candidate_label,
                if e.accepted() { "ACCEPTED:" } else { "refused:" },
                e.verdict(),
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
        if self.candidates_left_out > 0 {
            let _ = writeln!(
                out,
                "    ... and {} more candidates, not listed (at most {EXPLAIN_MAX_CANDIDATES} are)",
                self.candidates_left_out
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
    /// Segment grounding: chunk objects dropped because their boxes hold no segment of their own (a
    /// hallucination on a wall or floor, or no depth).
    #[serde(default)]
    pub objects_ungrounded: usize,
    /// Segment grounding: chunk objects dropped because other objects won every segment their boxes
    /// hold (mis-grounded on another object's surface).
    #[serde(default)]
    pub objects_outvoted: usize,
    /// Segments the chunk's views were cut into (segment grounding).
    #[serde(default)]
    pub segments: usize,
    /// Graph objects one earlier chunk saw, dropped because this chunk and an earlier one showed them
    /// in plain sight without confirming them (`confirm` settings).
    #[serde(default)]
    pub objects_unconfirmed: usize,
    /// Graph objects this chunk's views saw through often enough to mark them removed (`absence`).
    #[serde(default)]
    pub objects_removed: usize,
    /// Moves linked by this chunk: a node of an earlier visit that vanished, and a new node like it
    /// (`absence` settings, `docs/mapping.md`).
    #[serde(default)]
    pub objects_moved: usize,
    /// New nodes marked as having appeared between visits (an earlier visit saw free floor there).
    #[serde(default)]
    pub objects_added: usize,
    /// Relations retired because an end was marked removed.
    #[serde(default)]
    pub relations_retired: usize,
    /// Rooms of one type joined because they had grown into each other.
    #[serde(default)]
    pub rooms_merged: usize,
    /// Rooms dropped because nothing was left in them (see `docs/mapping.md`).
    #[serde(default)]
    pub rooms_dropped: usize,
    /// Rooms from the map: the floor plan's regions after the chunk (0 while the rooms come from the
    /// VLM's room types).
    #[serde(default)]
    pub room_regions: usize,
    /// Doorways between the floor plan's regions after the chunk.
    #[serde(default)]
    pub doorways: usize,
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

#[cfg(test)]
mod tests {
    use super::*;

    /// A record as `--explain` checkpoints held it before the rule and outcome were values.
    const OLD_RECORD: &str = r#"{"stage":"associate","chunk_object":2,"object":null,"label":"chair",
        "merged_into":null,"candidates":[{"candidate":4,"candidate_label":"chair","label":1.0,
        "description":0.0,"point_overlap":0.4,"box_overlap":0.9,"gap_m":0.0,"centroid_distance_m":0.1,
        "size_m":0.5,"tolerance_m":0.1,"crowded":false,"seen_inside":null,"same_room":null,
        "accepted":false,"verdict":"one frame showed both, yet they lie on one surface",
        "score":2.0,"same_surface":true},{"candidate":5,"candidate_label":"sofa",
        "label":0.1,"description":0.0,"point_overlap":0.0,"box_overlap":0.0,"gap_m":1.0,
        "centroid_distance_m":2.0,"size_m":0.5,"tolerance_m":0.1,"crowded":false,"seen_inside":null,
        "same_room":null,"accepted":false,"verdict":"labels unrelated (0.10 < 0.15)","score":0.1}]}"#;

    #[test]
    fn records_of_earlier_runs_read_with_their_rule_and_outcome() {
        let old: AssociationRecord = serde_json::from_str(OLD_RECORD).unwrap();
        let rules: Vec<Rule> = old.candidates.iter().map(|e| e.rule).collect();
        assert_eq!(rules, [Rule::SameSurface, Rule::LabelsUnrelated]);
        assert_eq!((old.stage, old.outcome), (Stage::Associate, Outcome::Dropped));
        assert_eq!(old.candidates[0].overlap, 0.9 * 0.9);
        // A record written now reads back as it was.
        let text = serde_json::to_string(&old).unwrap();
        assert!(
            text.contains("\"rule\":\"same_surface\"") && text.contains("\"outcome\":\"dropped\""),
            "{text}"
        );
        assert_eq!(serde_json::from_str::<AssociationRecord>(&text).unwrap(), old);
        for (verdict, rule) in [
            ("overlap 0.80 with the same kind of label", Rule::SameKindOverlap),
            ("overlap 0.80 with a related label", Rule::RelatedLabelOverlap),
            ("point overlap 0.90 alone", Rule::PointOverlapAlone),
            ("related label (0.50) without enough overlap (0.10)", Rule::RelatedLabelTooLittleOverlap),
            ("several of this kind close together: overlap needed", Rule::Crowded),
            ("adjacent part (0.10 m gap), seen inside the boxes (0.90)", Rule::AdjacentPart),
            ("centroids 0.10 m apart, within the tolerance 0.20 m", Rule::WithinTolerance),
            ("seen outside the boxes (0.10)", Rule::SeenOutside),
            ("too far: overlap 0.00, gap 1.00 m", Rule::TooFar),
            ("one frame showed both", Rule::ShownTogether),
        ] {
            let text = OLD_RECORD.replace("labels unrelated (0.10 < 0.15)", verdict);
            let r: AssociationRecord = serde_json::from_str(&text).unwrap();
            assert_eq!(r.candidates[1].rule, rule, "{verdict}");
        }
    }
}
