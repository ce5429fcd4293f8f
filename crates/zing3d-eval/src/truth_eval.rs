//! Evaluation against exact synthetic ground truth (`truth.json`): node matching by 3D overlap and
//! label, node precision, duplicates, wrong merges, recall, rooms, edges and geometric errors.
//!
//! The rules are defined in `docs/eval.md` ("Scene truth"); the doc comments here say the same in
//! brief.

use std::collections::{BTreeMap, BTreeSet};
use std::fmt::{self, Write as _};

use nalgebra::{Point3, Rotation3};
use serde::{Deserialize, Serialize};
use zing3d_geometry::{Aabb, GravityBox, WorldUp};
use zing3d_graph::{ObjectId, ObjectNode, SceneGraph};
use zing3d_scene2d::{PredicateKind, converse_predicate, normalize_predicate};

use crate::truth::{SceneTruth, TruthObject};

/// Default [`TruthEvalConfig::box_margin_m`]: a point within 5 cm of a truth box belongs to it
/// (depth noise and voxelisation put surface points a little outside tight boxes).
pub const DEFAULT_BOX_MARGIN_M: f64 = 0.05;
/// Default [`TruthEvalConfig::min_match_share`]: a node can match a truth object when at least a
/// fifth of its points lie in that object's box. Grounding by box and depth leaves much background
/// (floor, wall, the surface an object stands on) in node clouds: on the synthetic demo scenes a
/// correctly labelled node often has only 25-50% of its points in its object (thin objects such as
/// floor lamps less).
pub const DEFAULT_MIN_MATCH_SHARE: f64 = 0.2;
/// Default [`TruthEvalConfig::wrong_merge_share`]: a node with at least 20% of its points in each of
/// two truth objects that accept one of its label votes is a wrong merge.
pub const DEFAULT_WRONG_MERGE_SHARE: f64 = 0.2;
/// Default [`TruthEvalConfig::near_max_m`]: "next to" / "near" hold when the truth boxes are at most
/// 0.6 m apart (the mapping engine's `near_m`).
pub const DEFAULT_NEAR_MAX_M: f64 = 0.6;
/// Default [`TruthEvalConfig::contact_max_m`]: "touching", "leaning against", ... hold when the truth
/// boxes are at most 5 cm apart.
pub const DEFAULT_CONTACT_MAX_M: f64 = 0.05;
/// Default [`TruthEvalConfig::vertical_tolerance_m`]: "above" holds when the subject's bottom is at
/// most 5 cm below the object's top (and their footprints overlap).
pub const DEFAULT_VERTICAL_TOLERANCE_M: f64 = 0.05;

/// Sides of the covered box ([`NodeDetail`] ranking) are floored at this, metres, so flat objects
/// (rugs, pictures) still rank by area.
const MIN_COVER_SIDE_M: f64 = 0.01;
/// Distances to truth boxes within this are equal when attributing a point (f32 rounding, points on
/// a contact face such as a mug's bottom on a table top); the smaller box then wins. Metres.
const TIE_DISTANCE_M: f64 = 0.005;
/// Most entries of each failure list that `Display` prints.
const MAX_LISTED: usize = 10;
/// Most truth objects listed per node in [`NodeDetail::covers`].
const MAX_COVERS: usize = 5;

/// Which of a node's label votes decide whether its label fits a truth object.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum LabelRule {
    /// Only the winning label (what exports and queries show). The default.
    #[default]
    Winner,
    /// Any label the node was ever given (lenient: credits a right name that lost the vote).
    AnyVote,
}

/// Thresholds of [`evaluate_truth`]. Every field has a documented default (`DEFAULT_*`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct TruthEvalConfig {
    /// A point belongs to a truth object when it lies within this distance of the object's oriented
    /// box, metres. Default [`DEFAULT_BOX_MARGIN_M`].
    pub box_margin_m: f64,
    /// Least share of a node's points in a truth object for the pair to be a match candidate
    /// (without a cloud: box intersection over the smaller volume), in `[0, 1]`.
    /// Default [`DEFAULT_MIN_MATCH_SHARE`].
    pub min_match_share: f64,
    /// A node with at least this share of its points in each of two or more truth objects, each
    /// accepting one of the node's label votes, is a wrong merge. Default [`DEFAULT_WRONG_MERGE_SHARE`].
    pub wrong_merge_share: f64,
    /// Proximity predicates hold when the truth boxes' closest distance is at most this, metres.
    /// Default [`DEFAULT_NEAR_MAX_M`].
    pub near_max_m: f64,
    /// Contact predicates hold when the truth boxes' closest distance is at most this, metres.
    /// Default [`DEFAULT_CONTACT_MAX_M`].
    pub contact_max_m: f64,
    /// "above": the subject's bottom may be at most this below the object's top, metres.
    /// Default [`DEFAULT_VERTICAL_TOLERANCE_M`].
    pub vertical_tolerance_m: f64,
    /// Which label votes count. Default [`LabelRule::Winner`].
    pub label_rule: LabelRule,
}

impl Default for TruthEvalConfig {
    fn default() -> Self {
        Self {
            box_margin_m: DEFAULT_BOX_MARGIN_M,
            min_match_share: DEFAULT_MIN_MATCH_SHARE,
            wrong_merge_share: DEFAULT_WRONG_MERGE_SHARE,
            near_max_m: DEFAULT_NEAR_MAX_M,
            contact_max_m: DEFAULT_CONTACT_MAX_M,
            vertical_tolerance_m: DEFAULT_VERTICAL_TOLERANCE_M,
            label_rule: LabelRule::Winner,
        }
    }
}

// ----- labels -----

/// A label as compared: lower case, `_` read as a space, punctuation around words dropped, single
/// spaces, a leading article ("a", "an", "the") dropped. `"The  Dining_Chair."` -> `"dining chair"`.
pub fn normalize_label(label: &str) -> String {
    let lower = label.to_lowercase().replace('_', " ");
    let words: Vec<&str> = lower
        .split_whitespace()
        .map(|w| w.trim_matches(|c: char| !c.is_alphanumeric()))
        .filter(|w| !w.is_empty())
        .collect();
    let skip = usize::from(words.len() > 1 && matches!(words[0], "a" | "an" | "the"));
    words[skip..].join(" ")
}

/// Plurals that the suffix rules of [`singular`] get wrong.
const IRREGULAR_PLURALS: [(&str, &str); 28] = [
    ("people", "person"),
    ("children", "child"),
    ("men", "man"),
    ("women", "woman"),
    ("feet", "foot"),
    ("teeth", "tooth"),
    ("mice", "mouse"),
    ("shelves", "shelf"),
    ("bookshelves", "bookshelf"),
    ("knives", "knife"),
    ("leaves", "leaf"),
    ("halves", "half"),
    ("loaves", "loaf"),
    ("wolves", "wolf"),
    ("scarves", "scarf"),
    ("calves", "calf"),
    ("lives", "life"),
    ("wives", "wife"),
    ("thieves", "thief"),
    ("potatoes", "potato"),
    ("tomatoes", "tomato"),
    ("heroes", "hero"),
    ("echoes", "echo"),
    ("cookies", "cookie"),
    ("movies", "movie"),
    ("ties", "tie"),
    ("pies", "pie"),
    ("hoodies", "hoodie"),
];

/// Words ending in "s" that are not plurals (or have no singular).
const INVARIANT_WORDS: [&str; 12] = [
    "series", "species", "news", "gas", "lens", "canvas", "chess", "scissors", "jeans", "trousers", "pants",
    "shorts",
];

/// The singular of one lower-case English word: irregular plurals from a table, then "-ies" -> "-y",
/// "-sses"/"-ches"/"-shes"/"-xes"/"-zzes" -> drop "es", other "-s" -> drop "s" (not "-ss", "-us",
/// "-is"). `chairs` -> `chair`, `shelves` -> `shelf`, `boxes` -> `box`, `glasses` -> `glass`.
pub fn singular(word: &str) -> String {
    if let Some(&(_, s)) = IRREGULAR_PLURALS.iter().find(|(p, _)| *p == word) {
        return s.to_owned();
    }
    if word.len() <= 2 || INVARIANT_WORDS.contains(&word) {
        return word.to_owned();
    }
    if word.ends_with("ss") || word.ends_with("us") || word.ends_with("is") {
        return word.to_owned();
    }
    if let Some(stem) = word.strip_suffix("ies")
        && stem.len() >= 2
    {
        return format!("{stem}y");
    }
    for suffix in ["sses", "ches", "shes", "xes", "zzes"] {
        if word.ends_with(suffix) {
            return word[..word.len() - 2].to_owned();
        }
    }
    word.strip_suffix('s').unwrap_or(word).to_owned()
}

/// The head noun of a label: the last word of [`normalize_label`], singularised with [`singular`].
/// `"wooden dining chairs"` -> `"chair"`. Empty for an empty label.
pub fn head_noun(label: &str) -> String {
    normalize_label(label).rsplit(' ').next().map(singular).unwrap_or_default()
}

/// Whether two labels name the same kind of object: both non-empty and, after [`normalize_label`],
/// equal or with the same [`head_noun`]. `"chair"`, `"wooden chair"` and `"dining chairs"` are
/// compatible with `"dining chair"`; `"armchair"` and `"mug"` / `"cup"` are not.
pub fn labels_compatible(a: &str, b: &str) -> bool {
    let (na, nb) = (normalize_label(a), normalize_label(b));
    !na.is_empty() && !nb.is_empty() && (na == nb || head_noun(&na) == head_noun(&nb))
}

fn node_accepts(node: &ObjectNode, truth: &TruthObject, rule: LabelRule) -> bool {
    match rule {
        LabelRule::Winner => truth.accepts_label(node.label()),
        LabelRule::AnyVote => node.label_votes().iter().any(|(l, _)| truth.accepts_label(l)),
    }
}

// ----- predicates -----

/// A predicate's meaning, for judging against the truth: the shared [`PredicateKind`]s, with the four
/// directional kinds as one (the truth has no viewpoint to judge them from).
#[derive(Debug, Clone, PartialEq, Eq, PartialOrd, Ord)]
enum Pred {
    OnTopOf,
    Under,
    Inside,
    Contains,
    Near,
    Contact,
    Above,
    Below,
    Directional,
    Other(String),
}

impl Pred {
    fn of(predicate: &str) -> Self {
        match PredicateKind::of(predicate) {
            PredicateKind::OnTopOf => Self::OnTopOf,
            PredicateKind::Under => Self::Under,
            PredicateKind::Inside => Self::Inside,
            PredicateKind::Contains => Self::Contains,
            PredicateKind::Near => Self::Near,
            PredicateKind::Contact => Self::Contact,
            PredicateKind::Above => Self::Above,
            PredicateKind::Below => Self::Below,
            k if k.is_directional() => Self::Directional,
            _ => {
                let p = normalize_predicate(predicate);
                Self::Other(p.strip_prefix("is ").unwrap_or(&p).to_owned())
            }
        }
    }

    /// The predicate stating the same fact with subject and object swapped.
    fn converse(&self) -> Option<Self> {
        Some(match self {
            Self::OnTopOf => Self::Under,
            Self::Under => Self::OnTopOf,
            Self::Inside => Self::Contains,
            Self::Contains => Self::Inside,
            Self::Above => Self::Below,
            Self::Below => Self::Above,
            Self::Near | Self::Contact | Self::Directional => self.clone(),
            Self::Other(p) => Self::Other(converse_predicate(p)?),
        })
    }

    /// The canonical name, as reported.
    fn canonical(&self) -> &str {
        let kind = match self {
            Self::OnTopOf => PredicateKind::OnTopOf,
            Self::Under => PredicateKind::Under,
            Self::Inside => PredicateKind::Inside,
            Self::Contains => PredicateKind::Contains,
            Self::Near => PredicateKind::Near,
            Self::Contact => PredicateKind::Contact,
            Self::Above => PredicateKind::Above,
            Self::Below => PredicateKind::Below,
            Self::Directional => return "directional",
            Self::Other(p) => return p,
        };
        kind.canonical().unwrap_or_default()
    }
}

// ----- report types -----

/// How one graph node fares against the truth.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum NodeVerdict {
    /// The primary match of a truth object, label compatible, not a wrong merge.
    Correct,
    /// Label compatible with a truth object it lies in, whose primary match is another node.
    Duplicate,
    /// Covers two or more truth objects named by its label votes (see `docs/eval.md`), whether or not
    /// it is a primary match.
    WrongMerge,
    /// Lies in a truth object (a match candidate by overlap) but no such object accepts its label.
    Mislabelled,
    /// Lies in no truth object: most of it is background, or an unseen or absent object.
    Spurious,
}

impl NodeVerdict {
    /// As written in reports: `correct`, `duplicate`, `wrong_merge`, `mislabelled`, `spurious`.
    pub fn as_str(&self) -> &'static str {
        match self {
            Self::Correct => "correct",
            Self::Duplicate => "duplicate",
            Self::WrongMerge => "wrong_merge",
            Self::Mislabelled => "mislabelled",
            Self::Spurious => "spurious",
        }
    }

    /// Whether the node is a real object correctly labelled (counts for [`TruthReport::node_precision`]).
    pub fn is_correct_object(&self) -> bool {
        matches!(self, Self::Correct | Self::Duplicate)
    }
}

/// What became of one truth object.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum TruthStatus {
    /// It has a primary match.
    Matched,
    /// No primary match; a wrong-merge node covers it.
    Merged,
    /// No primary match; a node lies in it but carries an incompatible label.
    Mislabelled,
    /// Seen, but no node lies in it.
    Missed,
    /// Never seen in the sequence: not counted.
    Unseen,
}

impl TruthStatus {
    /// As written in reports: `matched`, `merged`, `mislabelled`, `missed`, `unseen`.
    pub fn as_str(&self) -> &'static str {
        match self {
            Self::Matched => "matched",
            Self::Merged => "merged",
            Self::Mislabelled => "mislabelled",
            Self::Missed => "missed",
            Self::Unseen => "unseen",
        }
    }
}

/// A node's overlap with one truth object.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct TruthShare {
    /// Truth object id.
    pub truth: u32,
    /// Share of the node's points attributed to it (without a cloud: box intersection over the smaller
    /// volume), in `[0, 1]`.
    pub share: f64,
}

/// One graph node and its verdict.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct NodeDetail {
    /// The graph node.
    pub node: ObjectId,
    /// Its (winning) label.
    pub label: String,
    /// The verdict.
    pub verdict: NodeVerdict,
    /// The truth object it stands for: its primary match, else the object it duplicates, else the one
    /// holding most of it.
    pub truth: Option<u32>,
    /// That truth object's label.
    pub truth_label: Option<String>,
    /// Its share in that truth object ([`TruthShare::share`]).
    pub overlap: Option<f64>,
    /// Whether the node is the primary match of `truth`.
    pub primary: bool,
    /// Whether any of its label votes (winner or not) names `truth`.
    pub vote_compatible: bool,
    /// Whether the node's overlap was measured on its cloud (else on its box).
    pub from_cloud: bool,
    /// `|node centroid - truth centroid|`, metres (primary matches only).
    pub centroid_error_m: Option<f64>,
    /// IoU of the node's and the truth's axis-aligned boxes (primary matches only).
    pub box_iou: Option<f64>,
    /// Room type of the room node it hangs under, if any.
    pub room_type: Option<String>,
    /// Whether `room_type` is the truth object's room type (correct and duplicate nodes with a room).
    pub room_correct: Option<bool>,
    /// The truth objects it overlaps, largest share first (at most 5).
    pub covers: Vec<TruthShare>,
}

/// One truth object and the nodes on it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TruthDetail {
    /// Truth object id.
    pub id: u32,
    /// Its canonical label.
    pub label: String,
    /// What became of it.
    pub status: TruthStatus,
    /// Its primary match.
    pub primary: Option<ObjectId>,
    /// Duplicate nodes on it.
    pub duplicates: Vec<ObjectId>,
    /// Wrong-merge nodes covering it (primary included when it is one).
    pub merged_into: Vec<ObjectId>,
    /// Mislabelled nodes lying in it.
    pub mislabelled: Vec<ObjectId>,
    /// The primary's share in it.
    pub overlap: Option<f64>,
    /// The primary's centroid error, metres.
    pub centroid_error_m: Option<f64>,
    /// The primary's box IoU.
    pub box_iou: Option<f64>,
    /// Volume of its oriented box, cubic metres.
    pub volume_m3: f64,
}

/// How one kept graph edge fares against the truth.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum EdgeVerdict {
    /// The relation holds in the truth.
    Correct,
    /// The relation does not hold in the truth.
    Wrong,
    /// Viewpoint-dependent (left of, right of, in front of, behind): not judged.
    Directional,
    /// A predicate the truth does not model ("used with", ...): not judged.
    UnknownPredicate,
    /// An end is not a correct or duplicate node, or both ends stand for one truth object: not judged.
    Unmatched,
}

impl EdgeVerdict {
    /// As written in reports.
    pub fn as_str(&self) -> &'static str {
        match self {
            Self::Correct => "correct",
            Self::Wrong => "wrong",
            Self::Directional => "directional",
            Self::UnknownPredicate => "unknown_predicate",
            Self::Unmatched => "unmatched",
        }
    }
}

/// One kept predicate of a graph relation and its verdict.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct EdgeDetail {
    /// Subject node.
    pub subject: ObjectId,
    /// The predicate as stored.
    pub predicate: String,
    /// Object node.
    pub object: ObjectId,
    /// The predicate's canonical meaning ("on top of", "next to", ...).
    pub canonical: String,
    /// Truth object of the subject node.
    pub subject_truth: Option<u32>,
    /// Truth object of the object node.
    pub object_truth: Option<u32>,
    /// The verdict.
    pub verdict: EdgeVerdict,
}

/// The result of [`evaluate_truth`]. Every ratio is `None` (JSON `null`) when its denominator is 0;
/// the JSON holds no NaN. `docs/eval.md` defines each field.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TruthReport {
    /// Seed of the truth's scene.
    pub seed: u64,
    /// Thresholds used.
    pub config: TruthEvalConfig,
    /// Graph nodes (objects).
    pub nodes: usize,
    /// Truth objects, seen or not.
    pub truth_objects: usize,
    /// Truth objects seen at least once.
    pub truth_objects_seen: usize,
    /// Seen truth objects with a primary match.
    pub matched: usize,
    /// Seen truth objects without a primary match (`truth_objects_seen - matched`).
    pub missed: usize,
    /// Nodes with verdict `correct`.
    pub correct: usize,
    /// Nodes with verdict `duplicate`.
    pub duplicates: usize,
    /// Nodes with verdict `wrong_merge`.
    pub wrong_merges: usize,
    /// Nodes with verdict `mislabelled`.
    pub mislabelled: usize,
    /// Nodes with verdict `spurious`.
    pub spurious: usize,
    /// `(correct + duplicates) / nodes`: the paper's node precision (duplicates are real, correctly
    /// labelled objects; they are counted in `duplicates` as well).
    pub node_precision: Option<f64>,
    /// `correct / nodes`: precision of distinct nodes (duplicates count as wrong).
    pub distinct_node_precision: Option<f64>,
    /// `matched / truth_objects_seen`.
    pub recall: Option<f64>,
    /// `nodes / truth_objects_seen`.
    pub object_count_ratio: Option<f64>,
    /// Correct and duplicate nodes with a room.
    pub rooms_judged: usize,
    /// Of those, nodes whose room type is their truth object's.
    pub rooms_correct: usize,
    /// `rooms_correct / rooms_judged`.
    pub room_precision: Option<f64>,
    /// Room nodes in the graph.
    #[serde(default)]
    pub room_nodes: usize,
    /// Of those, room nodes that hold no object.
    #[serde(default)]
    pub empty_room_nodes: usize,
    /// Rooms in the truth.
    #[serde(default)]
    pub truth_rooms: usize,
    /// Kept predicates (not contradicted) over all graph relations.
    pub edges: usize,
    /// Edges judged (verdict correct or wrong).
    pub edges_judged: usize,
    /// Edges that hold in the truth.
    pub edges_correct: usize,
    /// Edges not judged for their predicate: directional or unknown to the truth.
    pub edges_unjudged: usize,
    /// Edges not judged because an end is not matched.
    pub edges_unmatched: usize,
    /// `edges_correct / edges_judged`.
    pub edge_precision: Option<f64>,
    /// Median centroid error of primary matches, metres.
    pub centroid_error_median_m: Option<f64>,
    /// 90th percentile (nearest rank) of the centroid errors, metres.
    pub centroid_error_p90_m: Option<f64>,
    /// Median axis-aligned box IoU of primary matches.
    pub box_iou_median: Option<f64>,
    /// The simulator's own chunk precision (`sim_report.json`), set by the caller.
    pub sim_chunk_precision: Option<f64>,
    /// Per node, in id order.
    pub node_details: Vec<NodeDetail>,
    /// Per truth object, in truth order.
    pub truth_details: Vec<TruthDetail>,
    /// Per kept edge predicate, in (subject, object, predicate) order.
    pub edge_details: Vec<EdgeDetail>,
}

impl TruthReport {
    /// The detail of one node.
    pub fn node(&self, id: ObjectId) -> Option<&NodeDetail> {
        self.node_details.iter().find(|d| d.node == id)
    }

    /// The detail of one truth object.
    pub fn truth(&self, id: u32) -> Option<&TruthDetail> {
        self.truth_details.iter().find(|d| d.id == id)
    }

    /// No duplicates, wrong merges, mislabelled or spurious nodes, and every seen object matched.
    pub fn is_exact(&self) -> bool {
        self.duplicates == 0
            && self.wrong_merges == 0
            && self.mislabelled == 0
            && self.spurious == 0
            && self.missed == 0
    }
}

// ----- evaluation -----

/// A seen truth object with its geometry prepared once.
struct Prepared<'a> {
    object: &'a TruthObject,
    gravity_box: GravityBox,
    /// World AABB of the oriented box, grown by the margin: a cheap pre-filter.
    grown: Aabb,
    volume_m3: f64,
}

/// One node's overlap with one prepared truth object.
#[derive(Debug, Clone, Copy)]
struct Overlap {
    /// Index into the prepared list.
    truth: usize,
    share: f64,
    /// Volume of the part of the truth box the node covers (sides floored), cubic metres: ranks
    /// candidates so that the node covering most of an object is its primary.
    covered_m3: f64,
    /// Without a cloud: the node centroid lies within the margin of the truth box.
    centroid_inside: bool,
}

struct NodeEval<'a> {
    id: ObjectId,
    node: &'a ObjectNode,
    from_cloud: bool,
    /// Largest share first, then truth order.
    overlaps: Vec<Overlap>,
    wrong_merge: bool,
    /// For a wrong merge, the truth objects it covers (indices into the prepared list); else empty.
    merged: Vec<usize>,
}

fn floored_volume(b: &Aabb) -> f64 {
    let e = b.extent();
    e.iter().map(|s| s.max(MIN_COVER_SIDE_M)).product()
}

/// Overlaps of a node with a cloud: every finite point goes to the truth box it is nearest to among
/// those within the margin (distances under [`TIE_DISTANCE_M`] tie; ties go to the smaller box, then
/// truth order), so points in nested boxes (a book in a shelf) go to the inner object.
fn cloud_overlaps(
    node: &ObjectNode,
    prepared: &[Prepared<'_>],
    g_from_w: &Rotation3<f64>,
    margin_m: f64,
) -> Vec<Overlap> {
    let points: Vec<Point3<f64>> = node
        .cloud()
        .points
        .iter()
        .filter(|p| p.iter().all(|v| v.is_finite()))
        .map(|p| p.cast::<f64>())
        .collect();
    let Some(bounds) = Aabb::from_points(&node.cloud().points) else { return Vec::new() };
    let candidates: Vec<usize> =
        (0..prepared.len()).filter(|&i| prepared[i].grown.intersection(&bounds).is_some()).collect();
    let mut counts: BTreeMap<usize, (usize, Aabb)> = BTreeMap::new();
    for p in &points {
        let mut best: Option<(f64, f64, usize)> = None;
        for &i in &candidates {
            let t = &prepared[i];
            if !t.grown.contains(p) {
                continue;
            }
            let d = t.object.obb.distance_from_local(&t.object.obb.point_in_box(p, g_from_w));
            if d > margin_m {
                continue;
            }
            let d = if d <= TIE_DISTANCE_M { 0.0 } else { d };
            let key = (d, t.volume_m3, i);
            let better = best.is_none_or(|b| {
                key.0.total_cmp(&b.0).then(key.1.total_cmp(&b.1)).then(key.2.cmp(&b.2)).is_lt()
            });
            if better {
                best = Some(key);
            }
        }
        if let Some((_, _, i)) = best {
            let e = counts.entry(i).or_insert((0, Aabb { min: *p, max: *p }));
            e.0 += 1;
            e.1 = e.1.union(&Aabb { min: *p, max: *p });
        }
    }
    let n = points.len().max(1) as f64;
    counts
        .into_iter()
        .map(|(truth, (count, covered))| Overlap {
            truth,
            share: count as f64 / n,
            covered_m3: floored_volume(&covered),
            centroid_inside: false,
        })
        .collect()
}

/// Overlaps of a node without a cloud: box intersection over the smaller volume (the node's gravity
/// box, else its axis-aligned box, against the truth's oriented box); degenerate boxes fall back to
/// the centroid test alone.
fn box_overlaps(node: &ObjectNode, prepared: &[Prepared<'_>], up: WorldUp, margin_m: f64) -> Vec<Overlap> {
    let bbox = *node.bbox();
    let node_box =
        node.gravity_box().copied().or_else(|| GravityBox::fit(&bbox.corners().map(|p| p.cast::<f32>()), up));
    let centroid = node.centroid();
    let grown_node = bbox.inflated(margin_m);
    let mut out = Vec::new();
    for (i, t) in prepared.iter().enumerate() {
        if t.grown.intersection(&grown_node).is_none() {
            continue;
        }
        let centroid_inside = t.object.obb.distance_to_point(&centroid, up) <= margin_m;
        let (inter, node_volume) = match &node_box {
            Some(b) => (b.intersection_volume(&t.gravity_box), b.volume()),
            None => (0.0, 0.0),
        };
        let smaller = node_volume.min(t.volume_m3);
        let share = if smaller > 0.0 && inter.is_finite() {
            (inter / smaller).clamp(0.0, 1.0)
        } else if centroid_inside {
            1.0
        } else {
            0.0
        };
        if share <= 0.0 && !centroid_inside {
            continue;
        }
        let covered_m3 = bbox.intersection(&t.object.aabb()).map_or(0.0, |b| floored_volume(&b));
        out.push(Overlap { truth: i, share, covered_m3, centroid_inside });
    }
    out
}

fn ratio(num: usize, den: usize) -> Option<f64> {
    (den > 0).then(|| num as f64 / den as f64)
}

/// Median (mean of the two middle values for an even count) of the finite values.
fn median(values: &[f64]) -> Option<f64> {
    let mut v: Vec<f64> = values.iter().copied().filter(|x| x.is_finite()).collect();
    if v.is_empty() {
        return None;
    }
    v.sort_by(f64::total_cmp);
    let n = v.len();
    Some(if n % 2 == 1 { v[n / 2] } else { 0.5 * (v[n / 2 - 1] + v[n / 2]) })
}

/// The `q` quantile by nearest rank (`sorted[ceil(q n) - 1]`) of the finite values.
fn nearest_rank(values: &[f64], q: f64) -> Option<f64> {
    let mut v: Vec<f64> = values.iter().copied().filter(|x| x.is_finite()).collect();
    if v.is_empty() {
        return None;
    }
    v.sort_by(f64::total_cmp);
    let rank = (q * v.len() as f64).ceil() as usize;
    Some(v[rank.clamp(1, v.len()) - 1])
}

fn finite(x: f64) -> Option<f64> {
    x.is_finite().then_some(x)
}

/// Scores a graph against the exact truth of a synthetic scene (see `docs/eval.md`, "Scene truth").
///
/// 1. **Overlap.** Only seen truth objects take part. A node with a cloud gives each point to the truth
///    box it lies within `box_margin_m` of (nearest first; inner boxes win ties); its share in an object
///    is the fraction of its points given to it. A node without a cloud uses box intersection over the
///    smaller volume, and its centroid lying in the grown truth box also makes it a candidate.
/// 2. **Wrong merges.** With a cloud: shares of at least `wrong_merge_share` in two or more objects
///    that accept one of its label votes. Without: its box holds the centroids of two or more such
///    objects.
/// 3. **Assignment.** Candidates are pairs with share at least `min_match_share` (or the centroid
///    test) whose truth object accepts the node's label ([`LabelRule`], [`TruthObject::accepts_label`]).
///    They are taken greedily by covered volume, then share, clean nodes before wrong merges, node id,
///    truth order; each node and each truth object is used once. The pair taken is the primary match.
/// 4. **Verdicts.** Wrong merge, else correct (primary), else duplicate (a candidate whose object is
///    taken), else mislabelled (share or centroid test passes with an object that rejects the label),
///    else spurious.
/// 5. **Rooms, edges, errors** as the [`TruthReport`] fields say.
///
/// ```
/// use nalgebra::Point3;
/// use zing3d_eval::{SceneTruth, TruthEvalConfig, evaluate_truth};
/// use zing3d_geometry::{PointCloud, WorldUp};
/// use zing3d_graph::{ObjectNode, SceneGraph};
///
/// let truth = SceneTruth::from_json_str(
///     r#"{"format": "zing3d-scene-truth", "version": 1, "seed": 3, "world_up": [0, 0, 1],
///         "rooms": [{"id": 1, "room_type": "kitchen", "extent_min": [0, 0, 0],
///                    "extent_max": [4, 4, 2.5], "adjacent": []}],
///         "objects": [{"id": 1, "label": "dining chair", "synonyms": ["chair"],
///                      "category": "furniture", "colour": "red", "room": 1,
///                      "obb": {"centre": [1, 1, 0.45], "half_extents": [0.25, 0.25, 0.45], "yaw_rad": 0},
///                      "aabb_min": [0.75, 0.75, 0], "aabb_max": [1.25, 1.25, 0.9],
///                      "centroid": [1, 1, 0.45], "resting_on": null, "frames_visible": 12}],
///         "relations": []}"#,
/// )?;
/// let mut graph = SceneGraph::default();
/// let cloud = PointCloud::from_points(vec![Point3::new(1.0, 1.0, 0.1), Point3::new(1.1, 0.9, 0.8)]);
/// graph.insert_object(ObjectNode::from_cloud("wooden chair", cloud, WorldUp::z_up()).expect("finite"));
/// let report = evaluate_truth(&graph, &truth, &TruthEvalConfig::default());
/// assert_eq!((report.node_precision, report.recall, report.duplicates), (Some(1.0), Some(1.0), 0));
/// assert_eq!(report.edge_precision, None, "no edges to judge");
/// println!("{report}");
/// # Ok::<(), zing3d_eval::EvalError>(())
/// ```
pub fn evaluate_truth(graph: &SceneGraph, truth: &SceneTruth, cfg: &TruthEvalConfig) -> TruthReport {
    let up = truth.up();
    let g_from_w = up.gravity_from_world();
    let margin = cfg.box_margin_m.max(0.0);
    let prepared: Vec<Prepared<'_>> = truth
        .seen_objects()
        .map(|object| {
            let gravity_box = object.obb.to_gravity_box(up);
            Prepared {
                object,
                gravity_box,
                grown: gravity_box.to_aabb().inflated(margin),
                volume_m3: object.obb.volume_m3(),
            }
        })
        .collect();

    // 1-2. Overlaps and wrong merges.
    let mut evals: Vec<NodeEval<'_>> = graph
        .objects()
        .map(|(id, node)| {
            let from_cloud = !node.cloud().is_empty();
            let mut overlaps = if from_cloud {
                cloud_overlaps(node, &prepared, &g_from_w, margin)
            } else {
                box_overlaps(node, &prepared, up, margin)
            };
            overlaps.sort_by(|a, b| b.share.total_cmp(&a.share).then(a.truth.cmp(&b.truth)));
            // The truth objects the node covers, for the wrong-merge rule: only objects that one of
            // its label votes names, so a cloud that bleeds into the table under a mug is not a merge
            // but the votes a merge brings along ("chair" and "table") make one.
            let voted = |t: &TruthObject| node_accepts(node, t, LabelRule::AnyVote);
            let merged: Vec<usize> = if from_cloud {
                overlaps
                    .iter()
                    .filter(|o| o.share >= cfg.wrong_merge_share && voted(prepared[o.truth].object))
                    .map(|o| o.truth)
                    .collect()
            } else {
                (0..prepared.len())
                    .filter(|&i| {
                        let t = prepared[i].object;
                        node.bbox().contains(&t.centroid_point()) && voted(t)
                    })
                    .collect()
            };
            let wrong_merge = merged.len() >= 2;
            let merged = if wrong_merge { merged } else { Vec::new() };
            NodeEval { id, node, from_cloud, overlaps, wrong_merge, merged }
        })
        .collect();
    evals.sort_by_key(|e| e.id);

    // 3. Greedy assignment.
    let is_candidate = |o: &Overlap| o.share >= cfg.min_match_share || o.centroid_inside;
    let mut pairs: Vec<(usize, Overlap)> = Vec::new();
    for (ni, e) in evals.iter().enumerate() {
        for o in &e.overlaps {
            if is_candidate(o) && node_accepts(e.node, prepared[o.truth].object, cfg.label_rule) {
                pairs.push((ni, *o));
            }
        }
    }
    pairs.sort_by(|(na, a), (nb, b)| {
        b.covered_m3
            .total_cmp(&a.covered_m3)
            .then(b.share.total_cmp(&a.share))
            .then(evals[*na].wrong_merge.cmp(&evals[*nb].wrong_merge))
            .then(evals[*na].id.cmp(&evals[*nb].id))
            .then(a.truth.cmp(&b.truth))
    });
    let mut primary_of_truth: BTreeMap<usize, (usize, Overlap)> = BTreeMap::new();
    let mut primary_of_node: BTreeMap<usize, Overlap> = BTreeMap::new();
    for (ni, o) in pairs {
        if primary_of_truth.contains_key(&o.truth) || primary_of_node.contains_key(&ni) {
            continue;
        }
        primary_of_truth.insert(o.truth, (ni, o));
        primary_of_node.insert(ni, o);
    }

    // 4. Verdicts and node details.
    let room_of_truth = |t: &TruthObject| truth.room(t.room).map(|r| normalize_label(&r.room_type));
    let mut node_details = Vec::with_capacity(evals.len());
    let mut node_truth: BTreeMap<ObjectId, (NodeVerdict, Option<usize>)> = BTreeMap::new();
    for (ni, e) in evals.iter().enumerate() {
        let accepts = |o: &&Overlap| node_accepts(e.node, prepared[o.truth].object, cfg.label_rule);
        let primary = primary_of_node.get(&ni).copied();
        let duplicate_of = e.overlaps.iter().filter(|o| is_candidate(o)).find(accepts).copied();
        let mislabelled_in = e.overlaps.iter().find(|o| is_candidate(o)).copied();
        let (verdict, chosen) = if e.wrong_merge {
            (NodeVerdict::WrongMerge, primary.or_else(|| e.overlaps.first().copied()))
        } else if primary.is_some() {
            (NodeVerdict::Correct, primary)
        } else if duplicate_of.is_some() {
            (NodeVerdict::Duplicate, duplicate_of)
        } else if mislabelled_in.is_some() {
            (NodeVerdict::Mislabelled, mislabelled_in)
        } else {
            (NodeVerdict::Spurious, None)
        };
        let t = chosen.map(|o| prepared[o.truth].object);
        let is_primary = primary.is_some();
        let (centroid_error_m, box_iou) = match (is_primary, t) {
            (true, Some(t)) => (
                finite((e.node.centroid() - t.centroid_point()).norm()),
                finite(e.node.bbox().iou(&t.aabb())),
            ),
            _ => (None, None),
        };
        let room_type = e.node.room().and_then(|r| graph.room(r)).map(|r| r.room_type.clone());
        let room_correct = match (verdict.is_correct_object(), &room_type, t) {
            (true, Some(rt), Some(t)) => Some(room_of_truth(t).is_some_and(|tr| tr == normalize_label(rt))),
            _ => None,
        };
        node_truth.insert(e.id, (verdict, chosen.map(|o| o.truth)));
        node_details.push(NodeDetail {
            node: e.id,
            label: e.node.label().to_owned(),
            verdict,
            truth: t.map(|t| t.id),
            truth_label: t.map(|t| t.label.clone()),
            overlap: chosen.map(|o| o.share),
            primary: is_primary,
            vote_compatible: t.is_some_and(|t| node_accepts(e.node, t, LabelRule::AnyVote)),
            from_cloud: e.from_cloud,
            centroid_error_m,
            box_iou,
            room_type,
            room_correct,
            covers: e
                .overlaps
                .iter()
                .take(MAX_COVERS)
                .map(|o| TruthShare { truth: prepared[o.truth].object.id, share: o.share })
                .collect(),
        });
    }

    // Truth details.
    let index_of: BTreeMap<u32, usize> = prepared.iter().enumerate().map(|(i, p)| (p.object.id, i)).collect();
    let mut truth_details = Vec::with_capacity(truth.objects.len());
    for object in &truth.objects {
        let idx = index_of.get(&object.id).copied();
        let nodes_with = |v: NodeVerdict| -> Vec<ObjectId> {
            node_details
                .iter()
                .filter(|d| d.verdict == v && d.truth == Some(object.id) && !d.primary)
                .map(|d| d.node)
                .collect()
        };
        let merged_into: Vec<ObjectId> =
            evals.iter().filter(|e| idx.is_some_and(|i| e.merged.contains(&i))).map(|e| e.id).collect();
        let primary = idx.and_then(|i| primary_of_truth.get(&i));
        let primary_detail = primary.and_then(|(ni, _)| node_details.get(*ni));
        let mislabelled = nodes_with(NodeVerdict::Mislabelled);
        let status = if idx.is_none() {
            TruthStatus::Unseen
        } else if primary.is_some() {
            TruthStatus::Matched
        } else if !merged_into.is_empty() {
            TruthStatus::Merged
        } else if !mislabelled.is_empty() {
            TruthStatus::Mislabelled
        } else {
            TruthStatus::Missed
        };
        truth_details.push(TruthDetail {
            id: object.id,
            label: object.label.clone(),
            status,
            primary: primary_detail.map(|d| d.node),
            duplicates: nodes_with(NodeVerdict::Duplicate),
            merged_into,
            mislabelled,
            overlap: primary.map(|(_, o)| o.share),
            centroid_error_m: primary_detail.and_then(|d| d.centroid_error_m),
            box_iou: primary_detail.and_then(|d| d.box_iou),
            volume_m3: object.obb.volume_m3(),
        });
    }

    // 5. Edges.
    let edge_details = judge_edges(graph, truth, &prepared, &node_truth, cfg);

    let count = |v: NodeVerdict| node_details.iter().filter(|d| d.verdict == v).count();
    let correct = count(NodeVerdict::Correct);
    let duplicates = count(NodeVerdict::Duplicate);
    let nodes = node_details.len();
    let seen = prepared.len();
    let matched = primary_of_truth.len();
    let rooms_judged = node_details.iter().filter(|d| d.room_correct.is_some()).count();
    let rooms_correct = node_details.iter().filter(|d| d.room_correct == Some(true)).count();
    let edge_count = |v: EdgeVerdict| edge_details.iter().filter(|d| d.verdict == v).count();
    let edges_correct = edge_count(EdgeVerdict::Correct);
    let edges_judged = edges_correct + edge_count(EdgeVerdict::Wrong);
    let errors: Vec<f64> = node_details.iter().filter_map(|d| d.centroid_error_m).collect();
    let ious: Vec<f64> = node_details.iter().filter_map(|d| d.box_iou).collect();
    TruthReport {
        seed: truth.seed,
        config: cfg.clone(),
        nodes,
        truth_objects: truth.objects.len(),
        truth_objects_seen: seen,
        matched,
        missed: seen - matched,
        correct,
        duplicates,
        wrong_merges: count(NodeVerdict::WrongMerge),
        mislabelled: count(NodeVerdict::Mislabelled),
        spurious: count(NodeVerdict::Spurious),
        node_precision: ratio(correct + duplicates, nodes),
        distinct_node_precision: ratio(correct, nodes),
        recall: ratio(matched, seen),
        object_count_ratio: ratio(nodes, seen),
        rooms_judged,
        rooms_correct,
        room_precision: ratio(rooms_correct, rooms_judged),
        room_nodes: graph.num_rooms(),
        empty_room_nodes: graph.rooms().filter(|(id, _)| graph.room_objects(*id).next().is_none()).count(),
        truth_rooms: truth.rooms.len(),
        edges: edge_details.len(),
        edges_judged,
        edges_correct,
        edges_unjudged: edge_count(EdgeVerdict::Directional) + edge_count(EdgeVerdict::UnknownPredicate),
        edges_unmatched: edge_count(EdgeVerdict::Unmatched),
        edge_precision: ratio(edges_correct, edges_judged),
        centroid_error_median_m: median(&errors),
        centroid_error_p90_m: nearest_rank(&errors, 0.9),
        box_iou_median: median(&ious),
        sim_chunk_precision: None,
        node_details,
        truth_details,
        edge_details,
    }
}

/// The truth's facts: its relations and `resting_on` as (subject id, meaning, object id).
fn truth_facts(truth: &SceneTruth) -> BTreeSet<(u32, Pred, u32)> {
    let mut facts: BTreeSet<(u32, Pred, u32)> =
        truth.relations.iter().map(|r| (r.subject, Pred::of(&r.predicate), r.object)).collect();
    for o in &truth.objects {
        if let Some(base) = o.resting_on {
            facts.insert((o.id, Pred::OnTopOf, base));
        }
    }
    facts
}

fn judge_edges(
    graph: &SceneGraph,
    truth: &SceneTruth,
    prepared: &[Prepared<'_>],
    node_truth: &BTreeMap<ObjectId, (NodeVerdict, Option<usize>)>,
    cfg: &TruthEvalConfig,
) -> Vec<EdgeDetail> {
    let facts = truth_facts(truth);
    let vocabulary: BTreeSet<String> = facts
        .iter()
        .filter_map(|(_, p, _)| match p {
            Pred::Other(s) => Some(s.clone()),
            _ => None,
        })
        .collect();
    let matched = |id: ObjectId| -> Option<usize> {
        node_truth.get(&id).and_then(|(v, t)| if v.is_correct_object() { *t } else { None })
    };
    let mut out = Vec::new();
    for ((s, o), relation) in graph.relations() {
        for (predicate, _) in relation.live_predicates() {
            let pred = Pred::of(predicate);
            let (st, ot) = (matched(s), matched(o));
            let verdict = match (st, ot) {
                _ if pred == Pred::Directional => EdgeVerdict::Directional,
                (Some(a), Some(b)) if a != b => {
                    judge(&prepared[a], &pred, &prepared[b], &facts, &vocabulary, cfg)
                }
                _ => EdgeVerdict::Unmatched,
            };
            out.push(EdgeDetail {
                subject: s,
                predicate: predicate.to_owned(),
                object: o,
                canonical: pred.canonical().to_owned(),
                subject_truth: st.map(|i| prepared[i].object.id),
                object_truth: ot.map(|i| prepared[i].object.id),
                verdict,
            });
        }
    }
    out
}

/// Whether "`a` `pred` `b`" holds: stated by the truth (directly, or the converse the other way
/// round), else for proximity, contact and vertical predicates measured on the truth boxes.
fn judge(
    a: &Prepared<'_>,
    pred: &Pred,
    b: &Prepared<'_>,
    facts: &BTreeSet<(u32, Pred, u32)>,
    vocabulary: &BTreeSet<String>,
    cfg: &TruthEvalConfig,
) -> EdgeVerdict {
    let (ai, bi) = (a.object.id, b.object.id);
    let stated = facts.contains(&(ai, pred.clone(), bi))
        || pred.converse().is_some_and(|c| facts.contains(&(bi, c, ai)))
        // Proximity is one fact whatever word states it ("near" in the truth, "next to" in the graph).
        || (*pred == Pred::Near && facts.contains(&(bi, Pred::Near, ai)));
    if stated {
        return EdgeVerdict::Correct;
    }
    let holds = match pred {
        Pred::Near => a.gravity_box.distance_to_box(&b.gravity_box) <= cfg.near_max_m,
        Pred::Contact => a.gravity_box.distance_to_box(&b.gravity_box) <= cfg.contact_max_m,
        Pred::Above => is_above(a, b, cfg),
        Pred::Below => is_above(b, a, cfg),
        Pred::OnTopOf | Pred::Under | Pred::Inside | Pred::Contains => false,
        Pred::Other(p) => {
            let known =
                vocabulary.contains(p) || converse_predicate(p).is_some_and(|c| vocabulary.contains(&c));
            if !known {
                return EdgeVerdict::UnknownPredicate;
            }
            false
        }
        Pred::Directional => return EdgeVerdict::Directional,
    };
    if holds { EdgeVerdict::Correct } else { EdgeVerdict::Wrong }
}

/// `a`'s bottom at most `vertical_tolerance_m` below `b`'s top, and their footprints overlap.
fn is_above(a: &Prepared<'_>, b: &Prepared<'_>, cfg: &TruthEvalConfig) -> bool {
    let (a_bottom, _) = a.gravity_box.vertical_interval();
    let (_, b_top) = b.gravity_box.vertical_interval();
    a_bottom >= b_top - cfg.vertical_tolerance_m && a.gravity_box.footprint_overlap_area(&b.gravity_box) > 0.0
}

// ----- display -----

fn opt3(x: Option<f64>) -> String {
    x.map_or_else(|| "-".to_owned(), |v| format!("{v:.3}"))
}

fn opt2(x: Option<f64>) -> String {
    x.map_or_else(|| "-".to_owned(), |v| format!("{v:.2}"))
}

fn mean_of(values: impl Iterator<Item = Option<f64>>) -> Option<f64> {
    let v: Vec<f64> = values.flatten().filter(|x| x.is_finite()).collect();
    (!v.is_empty()).then(|| v.iter().sum::<f64>() / v.len() as f64)
}

const TABLE_HEADER: [&str; 12] = [
    "Scene",
    "Nodes",
    "Node prec.",
    "Duplicates",
    "Edge prec.",
    "Recall",
    "Wrong merges",
    "Count ratio",
    "Room prec.",
    "Cent. err med/p90 (m)",
    "Box IoU",
    "Sim chunk prec.",
];

fn table_row(name: &str, r: &TruthReport) -> Vec<String> {
    vec![
        name.to_owned(),
        r.nodes.to_string(),
        opt3(r.node_precision),
        r.duplicates.to_string(),
        opt3(r.edge_precision),
        opt3(r.recall),
        r.wrong_merges.to_string(),
        opt2(r.object_count_ratio),
        opt3(r.room_precision),
        format!("{} / {}", opt3(r.centroid_error_median_m), opt3(r.centroid_error_p90_m)),
        opt3(r.box_iou_median),
        opt3(r.sim_chunk_precision),
    ]
}

fn mean_row(rows: &[(String, &TruthReport)]) -> Vec<String> {
    let mean = |f: &dyn Fn(&TruthReport) -> Option<f64>| mean_of(rows.iter().map(|(_, r)| f(r)));
    let count = |f: &dyn Fn(&TruthReport) -> usize| mean(&|r| Some(f(r) as f64));
    vec![
        "mean".to_owned(),
        opt2(count(&|r| r.nodes)),
        opt3(mean(&|r| r.node_precision)),
        opt2(count(&|r| r.duplicates)),
        opt3(mean(&|r| r.edge_precision)),
        opt3(mean(&|r| r.recall)),
        opt2(count(&|r| r.wrong_merges)),
        opt2(mean(&|r| r.object_count_ratio)),
        opt3(mean(&|r| r.room_precision)),
        format!(
            "{} / {}",
            opt3(mean(&|r| r.centroid_error_median_m)),
            opt3(mean(&|r| r.centroid_error_p90_m))
        ),
        opt3(mean(&|r| r.box_iou_median)),
        opt3(mean(&|r| r.sim_chunk_precision)),
    ]
}

/// Several scenes as one Markdown table in the layout of the ZING-3D paper's Table I (Scene, Nodes,
/// Node prec., Duplicates, Edge prec.) with our extra columns (recall, wrong merges, count ratio, room
/// precision, centroid error median / p90, box IoU, the simulator's chunk precision). With more than
/// one row a last row holds the means over the scenes where each value is defined. `-` marks an
/// undefined value.
pub fn truth_table(rows: &[(String, &TruthReport)]) -> String {
    let mut cells: Vec<Vec<String>> = vec![TABLE_HEADER.iter().map(|h| (*h).to_owned()).collect()];
    cells.extend(rows.iter().map(|(name, r)| table_row(name, r)));
    if rows.len() > 1 {
        cells.push(mean_row(rows));
    }
    let widths: Vec<usize> = (0..TABLE_HEADER.len())
        .map(|c| cells.iter().map(|r| r[c].chars().count()).max().unwrap_or(0))
        .collect();
    let mut out = String::new();
    let line = |out: &mut String, row: &[String]| {
        out.push('|');
        for (cell, w) in row.iter().zip(&widths) {
            let _ = write!(out, " {cell:<w$} |");
        }
        out.push('\n');
    };
    line(&mut out, &cells[0]);
    let rule: Vec<String> = widths.iter().map(|w| "-".repeat(*w)).collect();
    line(&mut out, &rule);
    for row in &cells[1..] {
        line(&mut out, row);
    }
    out
}

fn ids(list: &[ObjectId]) -> String {
    list.iter().map(|id| id.0.to_string()).collect::<Vec<_>>().join(", ")
}

fn listed<T>(
    f: &mut fmt::Formatter<'_>,
    title: &str,
    items: &[T],
    show: impl Fn(&T) -> String,
) -> fmt::Result {
    if items.is_empty() {
        return Ok(());
    }
    writeln!(f, "  {title} ({}):", items.len())?;
    for item in items.iter().take(MAX_LISTED) {
        writeln!(f, "    {}", show(item))?;
    }
    if items.len() > MAX_LISTED {
        writeln!(f, "    ... and {} more", items.len() - MAX_LISTED)?;
    }
    Ok(())
}

impl fmt::Display for TruthReport {
    /// The one-row table of [`truth_table`], the counts, and the failure cases that explain a
    /// shortfall (duplicated objects, wrong merges, missed objects largest first, mislabelled and
    /// spurious nodes, wrong edges).
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&truth_table(&[(format!("seed {}", self.seed), self)]))?;
        writeln!(
            f,
            "nodes {}: correct {}, duplicates {}, wrong merges {}, mislabelled {}, spurious {}; \
             distinct node precision {}",
            self.nodes,
            self.correct,
            self.duplicates,
            self.wrong_merges,
            self.mislabelled,
            self.spurious,
            opt3(self.distinct_node_precision)
        )?;
        writeln!(
            f,
            "truth objects {} (seen {}): matched {}, missed {}",
            self.truth_objects, self.truth_objects_seen, self.matched, self.missed
        )?;
        writeln!(
            f,
            "edges {}: judged {}, correct {}, unjudged {} (directional or unknown), unmatched ends {}; \
             rooms judged {}, correct {}; room nodes {} ({} empty) for {} true rooms",
            self.edges,
            self.edges_judged,
            self.edges_correct,
            self.edges_unjudged,
            self.edges_unmatched,
            self.rooms_judged,
            self.rooms_correct,
            self.room_nodes,
            self.empty_room_nodes,
            self.truth_rooms
        )?;
        let node_label = |id: ObjectId| self.node(id).map_or_else(String::new, |d| d.label.clone());
        let duplicated: Vec<&TruthDetail> =
            self.truth_details.iter().filter(|t| !t.duplicates.is_empty()).collect();
        let merges: Vec<&NodeDetail> =
            self.node_details.iter().filter(|d| d.verdict == NodeVerdict::WrongMerge).collect();
        let mut missed: Vec<&TruthDetail> = self
            .truth_details
            .iter()
            .filter(|t| !matches!(t.status, TruthStatus::Matched | TruthStatus::Unseen))
            .collect();
        missed.sort_by(|a, b| b.volume_m3.total_cmp(&a.volume_m3).then(a.id.cmp(&b.id)));
        let mislabelled: Vec<&NodeDetail> =
            self.node_details.iter().filter(|d| d.verdict == NodeVerdict::Mislabelled).collect();
        let spurious: Vec<&NodeDetail> =
            self.node_details.iter().filter(|d| d.verdict == NodeVerdict::Spurious).collect();
        let wrong_edges: Vec<&EdgeDetail> =
            self.edge_details.iter().filter(|e| e.verdict == EdgeVerdict::Wrong).collect();
        if duplicated.is_empty()
            && merges.is_empty()
            && missed.is_empty()
            && mislabelled.is_empty()
            && spurious.is_empty()
            && wrong_edges.is_empty()
        {
            return writeln!(f, "failures: none");
        }
        writeln!(f, "failures:")?;
        listed(f, "duplicated truth objects", &duplicated, |t| {
            format!(
                "truth {} {:?}: primary node {}, duplicates {}",
                t.id,
                t.label,
                t.primary.map_or_else(|| "-".to_owned(), |p| p.0.to_string()),
                ids(&t.duplicates)
            )
        })?;
        listed(f, "wrong merges", &merges, |d| {
            let covers = d
                .covers
                .iter()
                .map(|c| format!("truth {} {:.0}%", c.truth, 100.0 * c.share))
                .collect::<Vec<_>>()
                .join(", ");
            format!("node {} {:?}: {covers}", d.node.0, d.label)
        })?;
        listed(f, "missed truth objects, largest first", &missed, |t| {
            let why = match t.status {
                TruthStatus::Merged => format!(" in wrong merge {}", ids(&t.merged_into)),
                TruthStatus::Mislabelled => format!(" under mislabelled {}", ids(&t.mislabelled)),
                _ => String::new(),
            };
            format!("truth {} {:?} ({:.3} m^3): {}{why}", t.id, t.label, t.volume_m3, t.status.as_str())
        })?;
        listed(f, "mislabelled nodes", &mislabelled, |d| {
            format!(
                "node {} {:?} on truth {} {:?} ({:.0}%){}",
                d.node.0,
                d.label,
                d.truth.map_or_else(|| "-".to_owned(), |t| t.to_string()),
                d.truth_label.as_deref().unwrap_or(""),
                100.0 * d.overlap.unwrap_or(0.0),
                if d.vote_compatible { ", a losing vote names it" } else { "" }
            )
        })?;
        listed(f, "spurious nodes", &spurious, |d| {
            let best = d
                .covers
                .first()
                .map_or_else(String::new, |c| format!(" (best: truth {} {:.0}%)", c.truth, 100.0 * c.share));
            format!("node {} {:?}{best}", d.node.0, d.label)
        })?;
        listed(f, "wrong edges", &wrong_edges, |e| {
            format!(
                "node {} {:?} {} node {} {:?} (truth {} -> {})",
                e.subject.0,
                node_label(e.subject),
                e.predicate,
                e.object.0,
                node_label(e.object),
                e.subject_truth.map_or_else(|| "-".to_owned(), |t| t.to_string()),
                e.object_truth.map_or_else(|| "-".to_owned(), |t| t.to_string())
            )
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::truth::{SCENE_TRUTH_FORMAT, SCENE_TRUTH_VERSION, TruthBox, TruthRelation, TruthRoom};
    use zing3d_geometry::PointCloud;
    use zing3d_graph::{CheckStatus, GraphConfig, ObjectGeometry, RoomNode};

    // ----- fixtures -----

    /// A seen truth object: an axis-aligned box (yaw 0) in room 1, centroid at the box centre.
    fn object(id: u32, label: &str, synonyms: &[&str], centre: [f64; 3], half: [f64; 3]) -> TruthObject {
        TruthObject {
            id,
            label: label.into(),
            synonyms: synonyms.iter().map(|s| (*s).to_owned()).collect(),
            category: "furniture".into(),
            colour: "red".into(),
            room: 1,
            obb: TruthBox { centre, half_extents: half, yaw_rad: 0.0 },
            aabb_min: [centre[0] - half[0], centre[1] - half[1], centre[2] - half[2]],
            aabb_max: [centre[0] + half[0], centre[1] + half[1], centre[2] + half[2]],
            centroid: centre,
            resting_on: None,
            frames_visible: 10,
        }
    }

    fn truth_of(objects: Vec<TruthObject>, relations: &[(u32, &str, u32)]) -> SceneTruth {
        SceneTruth {
            format: SCENE_TRUTH_FORMAT.into(),
            version: SCENE_TRUTH_VERSION,
            seed: 7,
            world_up: [0.0, 0.0, 1.0],
            rooms: vec![
                TruthRoom {
                    id: 1,
                    room_type: "kitchen".into(),
                    extent_min: [-5.0, -5.0, 0.0],
                    extent_max: [5.0, 5.0, 2.5],
                    adjacent: vec![2],
                },
                TruthRoom {
                    id: 2,
                    room_type: "bedroom".into(),
                    extent_min: [5.0, -5.0, 0.0],
                    extent_max: [10.0, 5.0, 2.5],
                    adjacent: vec![1],
                },
            ],
            objects,
            relations: relations
                .iter()
                .map(|&(subject, p, object)| TruthRelation { subject, predicate: p.into(), object })
                .collect(),
        }
    }

    /// Table (1) at the origin, a mug (2) on it, a chair (3) beside it, a lamp (4) far away.
    fn kitchen() -> SceneTruth {
        let mut mug = object(2, "mug", &["coffee mug"], [0.0, 0.0, 0.85], [0.05, 0.05, 0.05]);
        mug.resting_on = Some(1);
        truth_of(
            vec![
                object(1, "dining table", &["table"], [0.0, 0.0, 0.4], [0.6, 0.4, 0.4]),
                mug,
                object(3, "dining chair", &["chair", "seat"], [0.0, 0.8, 0.45], [0.25, 0.25, 0.45]),
                object(4, "floor lamp", &["lamp"], [3.0, 3.0, 0.8], [0.2, 0.2, 0.8]),
            ],
            &[(2, "on top of", 1), (3, "next to", 1)],
        )
    }

    /// Points on a 3-D grid filling the box `centre ± half`, faces included, spacing about 4 cm.
    fn box_cloud(centre: [f64; 3], half: [f64; 3]) -> PointCloud {
        let steps = |h: f64| ((2.0 * h / 0.04).round() as usize).max(1);
        let (nx, ny, nz) = (steps(half[0]), steps(half[1]), steps(half[2]));
        let mut points = Vec::new();
        for i in 0..=nx {
            for j in 0..=ny {
                for k in 0..=nz {
                    let at = |c: f64, h: f64, s: usize, n: usize| c - h + 2.0 * h * s as f64 / n as f64;
                    points.push(
                        Point3::new(
                            at(centre[0], half[0], i, nx),
                            at(centre[1], half[1], j, ny),
                            at(centre[2], half[2], k, nz),
                        )
                        .cast::<f32>(),
                    );
                }
            }
        }
        PointCloud::from_points(points)
    }

    fn cloud_of_truth(t: &TruthObject) -> PointCloud {
        box_cloud(t.obb.centre, t.obb.half_extents)
    }

    fn node_from(label: &str, cloud: PointCloud) -> ObjectNode {
        ObjectNode::from_cloud(label, cloud, WorldUp::z_up()).expect("finite cloud")
    }

    fn empty_graph() -> SceneGraph {
        SceneGraph::new(GraphConfig::default()).expect("default config")
    }

    /// One node per truth object, with its label and cloud.
    fn exact_graph(truth: &SceneTruth) -> (SceneGraph, Vec<ObjectId>) {
        let mut g = empty_graph();
        let ids =
            truth.objects.iter().map(|t| g.insert_object(node_from(&t.label, cloud_of_truth(t)))).collect();
        (g, ids)
    }

    fn eval(g: &SceneGraph, t: &SceneTruth) -> TruthReport {
        evaluate_truth(g, t, &TruthEvalConfig::default())
    }

    fn verdict(r: &TruthReport, id: ObjectId) -> NodeVerdict {
        r.node(id).expect("node in report").verdict
    }

    // ----- labels -----

    #[test]
    fn singular_and_head_nouns() {
        for (plural, one) in [
            ("chairs", "chair"),
            ("shelves", "shelf"),
            ("boxes", "box"),
            ("glasses", "glass"),
            ("benches", "bench"),
            ("batteries", "battery"),
            ("cookies", "cookie"),
            ("stoves", "stove"),
            ("shoes", "shoe"),
            ("glass", "glass"),
            ("cactus", "cactus"),
            ("lens", "lens"),
            ("chair", "chair"),
            ("tv", "tv"),
        ] {
            assert_eq!(singular(plural), one, "{plural}");
        }
        assert_eq!(normalize_label("  The  Dining_Chair. "), "dining chair");
        assert_eq!(head_noun("Wooden dining CHAIRS"), "chair");
        assert_eq!(head_noun(""), "");
    }

    #[test]
    fn label_compatibility_by_head_noun_name_and_synonyms() {
        let t = object(1, "dining chair", &["seat", "kitchen stool"], [0.0; 3], [0.1; 3]);
        for ok in ["chair", "wooden chair", "Dining  Chairs", "dining chair", "seat", "stools", "a chair"] {
            assert!(t.accepts_label(ok), "{ok}");
        }
        for bad in ["armchair", "table", "", "chair cushion"] {
            assert!(!t.accepts_label(bad), "{bad}");
        }
        let mug = object(2, "mug", &[], [0.0; 3], [0.1; 3]);
        assert!(!mug.accepts_label("cup"));
        assert!(labels_compatible("coffee mugs", "mug"));
    }

    // ----- nodes -----

    #[test]
    fn exact_graph_is_exact() {
        let truth = kitchen();
        let (g, ids) = exact_graph(&truth);
        let r = eval(&g, &truth);
        assert!(r.is_exact(), "{r}");
        assert_eq!((r.nodes, r.truth_objects, r.truth_objects_seen, r.matched), (4, 4, 4, 4));
        assert_eq!(
            (r.node_precision, r.distinct_node_precision, r.recall),
            (Some(1.0), Some(1.0), Some(1.0))
        );
        assert_eq!((r.duplicates, r.wrong_merges, r.missed, r.spurious), (0, 0, 0, 0));
        assert_eq!(r.object_count_ratio, Some(1.0));
        for (id, t) in ids.iter().zip(&truth.objects) {
            let d = r.node(*id).expect("node");
            assert_eq!((d.verdict, d.truth, d.primary), (NodeVerdict::Correct, Some(t.id), true));
            assert!(d.from_cloud);
            assert!(d.overlap.expect("overlap") > 0.99, "{d:?}");
        }
        assert!(r.centroid_error_median_m.expect("defined") < 1e-3);
        assert!(r.box_iou_median.expect("defined") > 0.99);
        assert_eq!(r.truth(2).expect("mug").status, TruthStatus::Matched);
    }

    #[test]
    fn a_split_object_gives_one_duplicate_and_the_larger_part_is_primary() {
        let truth = kitchen();
        let (mut g, ids) = exact_graph(&truth);
        // Replace the table by a large part (x < 0.2) and a small part (x > 0.3).
        g.remove_object(ids[0]);
        let big = g.insert_object(node_from("table", box_cloud([-0.2, 0.0, 0.4], [0.4, 0.4, 0.4])));
        let small = g.insert_object(node_from("coffee table", box_cloud([0.45, 0.0, 0.4], [0.15, 0.4, 0.4])));
        let r = eval(&g, &truth);
        assert_eq!(r.duplicates, 1, "{r}");
        assert_eq!(verdict(&r, big), NodeVerdict::Correct);
        assert_eq!(verdict(&r, small), NodeVerdict::Duplicate);
        let table = r.truth(1).expect("table");
        assert_eq!((table.primary, table.duplicates.clone()), (Some(big), vec![small]));
        // The paper's node precision counts the duplicate as a correct object; the distinct one does not.
        assert_eq!(r.node_precision, Some(1.0));
        assert_eq!(r.distinct_node_precision, Some(0.8));
        assert_eq!(r.recall, Some(1.0));
        assert_eq!(r.object_count_ratio, Some(1.25));
        let text = r.to_string();
        assert!(text.contains("duplicated truth objects (1)"), "{text}");
    }

    #[test]
    fn a_merged_pair_is_one_wrong_merge() {
        let t1 = object(1, "dining chair", &["chair"], [0.0, 0.0, 0.45], [0.25, 0.25, 0.45]);
        let t2 = object(2, "dining chair", &["chair"], [0.6, 0.0, 0.45], [0.25, 0.25, 0.45]);
        let truth = truth_of(vec![t1.clone(), t2.clone()], &[]);
        let mut g = empty_graph();
        let mut cloud = cloud_of_truth(&t1);
        cloud.extend(&cloud_of_truth(&t2));
        let merged = g.insert_object(node_from("chair", cloud));
        let r = eval(&g, &truth);
        assert_eq!(r.wrong_merges, 1, "{r}");
        assert_eq!(verdict(&r, merged), NodeVerdict::WrongMerge);
        assert_eq!(r.node(merged).expect("node").covers.len(), 2);
        // The merge is the primary match of one chair; the other is missed (merged).
        assert_eq!((r.matched, r.missed), (1, 1));
        assert_eq!(r.node_precision, Some(0.0));
        let statuses: Vec<TruthStatus> = r.truth_details.iter().map(|t| t.status).collect();
        assert!(statuses.contains(&TruthStatus::Merged) && statuses.contains(&TruthStatus::Matched));
        assert!(r.truth_details.iter().all(|t| t.merged_into == [merged]));
        let text = r.to_string();
        assert!(text.contains("wrong merges (1)") && text.contains("in wrong merge"), "{text}");
    }

    #[test]
    fn bleed_into_a_supporting_object_is_not_a_merge_but_carried_votes_make_one() {
        let truth = kitchen();
        let (mut g, ids) = exact_graph(&truth);
        // The mug's cloud also holds as many points of the table top around it (box-and-depth bleed).
        g.remove_object(ids[1]);
        let mut cloud = cloud_of_truth(&truth.objects[1]);
        cloud.extend(&box_cloud([0.0, 0.0, 0.78], [0.2, 0.2, 0.02]));
        let mug = g.insert_object(node_from("mug", cloud.clone()));
        let r = eval(&g, &truth);
        let d = r.node(mug).expect("node");
        assert!(d.covers.len() == 2 && d.covers.iter().all(|c| c.share >= 0.2), "{d:?}");
        assert_eq!((d.verdict, d.truth), (NodeVerdict::Correct, Some(2)), "{r}");
        // The same node after association merged a "table" observation into it: a wrong merge.
        if let Some(n) = g.object_mut(mug) {
            n.vote_label("table", 1); // Ties with "mug"; the smaller label, "mug", still wins.
        }
        let r = eval(&g, &truth);
        assert_eq!((verdict(&r, mug), r.wrong_merges), (NodeVerdict::WrongMerge, 1), "{r}");
        // Still the mug's primary match (the table has its own, larger node).
        assert_eq!(r.truth(2).and_then(|t| t.primary), Some(mug));
        assert_eq!(r.truth(1).expect("table").merged_into, [mug]);
    }

    #[test]
    fn a_node_with_much_background_still_matches() {
        let crate_box = object(1, "storage box", &[], [0.0, 0.0, 0.2], [0.1, 0.1, 0.1]);
        let truth = truth_of(vec![crate_box.clone()], &[]);
        let mut g = empty_graph();
        // A third of the points in the box, the rest on the floor beside it (no truth object there).
        let mut cloud = cloud_of_truth(&crate_box);
        let floor = box_cloud([0.0, 0.0, -0.1], [1.0, 1.0, 0.02]);
        cloud.extend(&PointCloud::from_points(floor.points[..2 * cloud.len()].to_vec()));
        let node = g.insert_object(node_from("box", cloud));
        let r = eval(&g, &truth);
        let d = r.node(node).expect("node");
        assert!((d.overlap.expect("matched") - 1.0 / 3.0).abs() < 0.01, "{d:?}");
        assert_eq!(d.verdict, NodeVerdict::Correct, "{r}");
        assert!(d.centroid_error_m.expect("primary") > 0.2, "the background pulls the centroid away");
    }

    #[test]
    fn a_mug_labelled_cup_is_mislabelled_and_any_vote_rule_accepts_a_losing_vote() {
        let truth = kitchen();
        let (mut g, ids) = exact_graph(&truth);
        let mug = ids[1];
        if let Some(n) = g.object_mut(mug) {
            n.vote_label("cup", 3);
        }
        let r = eval(&g, &truth);
        let d = r.node(mug).expect("node");
        assert_eq!((d.verdict, d.truth, d.vote_compatible), (NodeVerdict::Mislabelled, Some(2), true));
        assert!(!d.verdict.is_correct_object());
        assert_eq!(r.truth(2).expect("mug").status, TruthStatus::Mislabelled);
        assert_eq!((r.mislabelled, r.matched, r.node_precision), (1, 3, Some(0.75)));
        assert!(r.to_string().contains("a losing vote names it"));

        let lenient = TruthEvalConfig { label_rule: LabelRule::AnyVote, ..TruthEvalConfig::default() };
        assert_eq!(verdict(&evaluate_truth(&g, &truth, &lenient), mug), NodeVerdict::Correct);
    }

    #[test]
    fn synonyms_and_modifiers_are_accepted() {
        let truth = kitchen();
        let mut g = empty_graph();
        let labels = ["wooden table", "coffee mugs", "seat", "lamp"];
        let ids: Vec<ObjectId> = truth
            .objects
            .iter()
            .zip(labels)
            .map(|(t, l)| g.insert_object(node_from(l, cloud_of_truth(t))))
            .collect();
        let r = eval(&g, &truth);
        assert!(r.is_exact(), "{r}");
        assert!(ids.iter().all(|&id| verdict(&r, id) == NodeVerdict::Correct));
    }

    #[test]
    fn spurious_node_and_unseen_truth_objects() {
        let mut truth = kitchen();
        // A fifth object never seen: it neither counts against recall nor takes part in matching.
        let mut hidden = object(5, "book", &[], [3.0, -3.0, 0.1], [0.1, 0.1, 0.05]);
        hidden.frames_visible = 0;
        truth.objects.push(hidden);
        let (mut g, _) = exact_graph(&truth);
        let ghost = g.insert_object(node_from("ghost", box_cloud([-3.0, -3.0, 1.0], [0.1, 0.1, 0.1])));
        let r = eval(&g, &truth);
        assert_eq!((r.truth_objects, r.truth_objects_seen, r.matched, r.missed), (5, 4, 4, 0));
        assert_eq!(r.recall, Some(1.0));
        assert_eq!(r.truth(5).expect("book").status, TruthStatus::Unseen);
        // The node on the unseen book's box is spurious: unseen objects take no part.
        assert_eq!(verdict(&r, ghost), NodeVerdict::Spurious);
        let book_node_id = g.object_ids().nth(4).expect("five nodes before the ghost");
        assert_eq!(verdict(&r, book_node_id), NodeVerdict::Spurious);
        assert_eq!(r.spurious, 2);
        assert!(r.to_string().contains("spurious nodes (2)"));
    }

    #[test]
    fn empty_graph_has_zero_recall_and_undefined_precision() {
        let truth = kitchen();
        let r = eval(&empty_graph(), &truth);
        assert_eq!((r.recall, r.node_precision, r.edge_precision), (Some(0.0), None, None));
        assert_eq!((r.centroid_error_median_m, r.box_iou_median, r.room_precision), (None, None, None));
        assert_eq!((r.missed, r.nodes), (4, 0));
        let json = serde_json::to_string(&r).expect("serializes");
        assert!(!json.contains("NaN") && json.contains(r#""node_precision":null"#), "{json}");
        let text = r.to_string();
        assert!(text.contains("missed truth objects, largest first (4)"), "{text}");
        // Largest first: the table, then the lamp.
        let table_at = text.find("\"dining table\"").expect("listed");
        let lamp_at = text.find("\"floor lamp\"").expect("listed");
        assert!(table_at < lamp_at);
    }

    #[test]
    fn centroid_error_and_box_iou_of_primary_matches() {
        let truth = kitchen();
        let mut g = empty_graph();
        let shifts = [0.0, 0.02, 0.04, 0.1];
        let ids: Vec<ObjectId> = truth
            .objects
            .iter()
            .zip(shifts)
            .map(|(t, dx)| {
                let c = t.obb.centre;
                g.insert_object(node_from(&t.label, box_cloud([c[0] + dx, c[1], c[2]], t.obb.half_extents)))
            })
            .collect();
        let r = eval(&g, &truth);
        assert_eq!(r.matched, 4, "{r}");
        for (id, dx) in ids.iter().zip(shifts) {
            let e = r.node(*id).and_then(|d| d.centroid_error_m).expect("primary");
            assert!((e - dx).abs() < 1e-3, "{e} vs {dx}");
        }
        assert!((r.centroid_error_median_m.expect("defined") - 0.03).abs() < 1e-3);
        assert!((r.centroid_error_p90_m.expect("defined") - 0.1).abs() < 1e-3);
        let mug_iou = r.node(ids[1]).and_then(|d| d.box_iou).expect("primary");
        // Mug 10 cm wide shifted 2 cm: IoU = 8 / 12.
        assert!((mug_iou - 8.0 / 12.0).abs() < 0.02, "{mug_iou}");
    }

    #[test]
    fn nodes_without_clouds_match_by_box() {
        let truth = kitchen();
        let mut g = empty_graph();
        for t in &truth.objects {
            g.insert_object(ObjectNode::new(&t.label, ObjectGeometry::from_aabb(t.aabb())));
        }
        // A box covering both the table and the chair, labelled table: it holds one table centroid only,
        // so by the box rule it is not a wrong merge but a duplicate of the table.
        let both = Aabb::new(Point3::new(-0.6, -0.4, 0.0), Point3::new(0.6, 1.05, 0.9));
        let big = g.insert_object(ObjectNode::new("table", ObjectGeometry::from_aabb(both)));
        let r = eval(&g, &truth);
        assert_eq!(r.matched, 4, "{r}");
        assert!(r.node_details.iter().all(|d| !d.from_cloud));
        assert_eq!(verdict(&r, big), NodeVerdict::Duplicate);
        // Two chairs under one box labelled chair: a wrong merge.
        let c1 = object(1, "chair", &[], [0.0, 0.0, 0.45], [0.25, 0.25, 0.45]);
        let c2 = object(2, "chair", &[], [0.6, 0.0, 0.45], [0.25, 0.25, 0.45]);
        let chairs = truth_of(vec![c1, c2], &[]);
        let mut g = empty_graph();
        let span = Aabb::new(Point3::new(-0.25, -0.25, 0.0), Point3::new(0.85, 0.25, 0.9));
        let merged = g.insert_object(ObjectNode::new("chair", ObjectGeometry::from_aabb(span)));
        let r = eval(&g, &chairs);
        assert_eq!((verdict(&r, merged), r.wrong_merges, r.matched), (NodeVerdict::WrongMerge, 1, 1));
    }

    #[test]
    fn points_in_nested_boxes_go_to_the_inner_object() {
        // A book inside a shelf: the book node's points lie in both boxes.
        let shelf = object(1, "bookshelf", &["shelf"], [0.0, 0.0, 1.0], [0.4, 0.2, 1.0]);
        let book = object(2, "book", &[], [0.0, 0.0, 1.0], [0.1, 0.1, 0.12]);
        let truth = truth_of(vec![shelf.clone(), book.clone()], &[(2, "inside", 1)]);
        let mut g = empty_graph();
        let s = g.insert_object(node_from("shelves", cloud_of_truth(&shelf)));
        let b = g.insert_object(node_from("books", cloud_of_truth(&book)));
        g.add_relation(b, "in", s, 1).expect("objects exist");
        let r = eval(&g, &truth);
        assert_eq!((verdict(&r, s), verdict(&r, b)), (NodeVerdict::Correct, NodeVerdict::Correct), "{r}");
        assert_eq!(r.node(b).and_then(|d| d.overlap), Some(1.0));
        assert_eq!(r.edge_precision, Some(1.0));
    }

    #[test]
    fn greedy_assignment_is_deterministic_and_one_to_one() {
        let truth = kitchen();
        let (mut g, _) = exact_graph(&truth);
        // A second full copy of the chair: same overlap, so the smaller id stays primary.
        let chair = &truth.objects[2];
        let copy = g.insert_object(node_from("chair", cloud_of_truth(chair)));
        let a = eval(&g, &truth);
        let b = eval(&g, &truth);
        assert_eq!(a, b);
        assert_eq!(verdict(&a, copy), NodeVerdict::Duplicate);
        assert_eq!(a.truth(3).and_then(|t| t.primary), Some(ObjectId(2)));
    }

    // ----- rooms -----

    #[test]
    fn room_precision_compares_room_types() {
        let truth = kitchen();
        let (mut g, ids) = exact_graph(&truth);
        let kitchen_room = g.insert_room(RoomNode::new("Kitchen"));
        let bedroom = g.insert_room(RoomNode::new("bedroom"));
        g.insert_room(RoomNode::new("kitchen").with_instance(2));
        g.set_object_room(ids[0], Some(kitchen_room)).expect("exists");
        g.set_object_room(ids[1], Some(kitchen_room)).expect("exists");
        g.set_object_room(ids[2], Some(bedroom)).expect("exists");
        let r = eval(&g, &truth);
        assert_eq!((r.rooms_judged, r.rooms_correct), (3, 2));
        assert_eq!((r.room_nodes, r.empty_room_nodes, r.truth_rooms), (3, 1, truth.rooms.len()));
        assert!(r.to_string().contains("room nodes 3 (1 empty) for"), "{r}");
        assert!((r.room_precision.expect("defined") - 2.0 / 3.0).abs() < 1e-12);
        assert_eq!(r.node(ids[2]).and_then(|d| d.room_correct), Some(false));
        assert_eq!(r.node(ids[3]).and_then(|d| d.room_correct), None);
    }

    // ----- edges -----

    #[test]
    fn a_true_and_a_false_on_top_of_give_edge_precision_one_half() {
        let truth = kitchen();
        let (mut g, ids) = exact_graph(&truth);
        let (table, mug, chair, lamp) = (ids[0], ids[1], ids[2], ids[3]);
        g.add_relation(mug, "on", table, 1).expect("objects exist");
        g.add_relation(chair, "on top of", table, 1).expect("objects exist");
        // Not judged: directional, contradicted (not kept), and a predicate the truth does not model.
        g.add_relation(lamp, "left of", chair, 1).expect("objects exist");
        g.add_relation(lamp, "on top of", mug, 1).expect("objects exist");
        g.set_predicate_status(lamp, mug, "on top of", CheckStatus::Contradicted).expect("exists");
        g.add_relation(mug, "used with", chair, 1).expect("objects exist");
        let r = eval(&g, &truth);
        assert_eq!((r.edges, r.edges_judged, r.edges_correct), (4, 2, 1), "{r}");
        assert_eq!((r.edges_unjudged, r.edges_unmatched), (2, 0));
        assert_eq!(r.edge_precision, Some(0.5));
        let wrong = r.edge_details.iter().find(|e| e.verdict == EdgeVerdict::Wrong).expect("one wrong");
        assert_eq!((wrong.subject, wrong.object, wrong.canonical.as_str()), (chair, table, "on top of"));
        assert!(r.to_string().contains("wrong edges (1)"));
    }

    #[test]
    fn converse_and_symmetric_statements_count_as_correct() {
        let truth = kitchen();
        let (mut g, ids) = exact_graph(&truth);
        let (table, mug, chair, lamp) = (ids[0], ids[1], ids[2], ids[3]);
        // The truth says "mug on top of table" and "chair next to table".
        g.add_relation(table, "under", mug, 1).expect("objects exist");
        g.add_relation(table, "beside", chair, 1).expect("objects exist");
        g.add_relation(mug, "above", table, 1).expect("objects exist");
        // Proximity judged from the boxes: the lamp is about 3 m from everything.
        g.add_relation(lamp, "near", table, 1).expect("objects exist");
        // "under" the wrong way round.
        g.add_relation(mug, "under", table, 1).expect("objects exist");
        let r = eval(&g, &truth);
        let verdicts: Vec<(ObjectId, &str, EdgeVerdict)> =
            r.edge_details.iter().map(|e| (e.subject, e.predicate.as_str(), e.verdict)).collect();
        use EdgeVerdict::{Correct, Wrong};
        assert_eq!(
            verdicts,
            [
                (table, "under", Correct),
                (table, "beside", Correct),
                (mug, "above", Correct),
                (mug, "under", Wrong),
                (lamp, "near", Wrong),
            ]
        );
        assert_eq!(r.edge_precision, Some(0.6));
    }

    #[test]
    fn proximity_from_boxes_and_edges_on_unmatched_nodes() {
        let truth = kitchen();
        let (mut g, ids) = exact_graph(&truth);
        // Mug and chair are not listed as next to each other, but their boxes are 0.5 m apart.
        g.add_relation(ids[1], "next to", ids[2], 1).expect("objects exist");
        let ghost = g.insert_object(node_from("ghost", box_cloud([-3.0, -3.0, 1.0], [0.1, 0.1, 0.1])));
        g.add_relation(ghost, "next to", ids[0], 1).expect("objects exist");
        let r = eval(&g, &truth);
        assert_eq!((r.edges_judged, r.edges_correct, r.edges_unmatched), (1, 1, 1));
        let tight = TruthEvalConfig { near_max_m: 0.2, ..TruthEvalConfig::default() };
        assert_eq!(evaluate_truth(&g, &truth, &tight).edge_precision, Some(0.0));
    }

    // ----- output -----

    #[test]
    fn report_serializes_with_the_documented_keys_and_round_trips() {
        let truth = kitchen();
        let (g, _) = exact_graph(&truth);
        let mut r = eval(&g, &truth);
        r.sim_chunk_precision = Some(0.9);
        let json = serde_json::to_value(&r).expect("serializes");
        for key in [
            "node_precision",
            "recall",
            "duplicates",
            "wrong_merges",
            "object_count_ratio",
            "room_precision",
            "edge_precision",
            "edges_unjudged",
            "centroid_error_median_m",
            "centroid_error_p90_m",
            "box_iou_median",
            "nodes",
            "truth_objects",
            "truth_objects_seen",
            "matched",
            "missed",
            "spurious",
            "edges_judged",
            "edges_correct",
            "sim_chunk_precision",
            "node_details",
            "truth_details",
            "edge_details",
        ] {
            assert!(json.get(key).is_some(), "missing {key}");
        }
        assert_eq!(json["node_details"][0]["verdict"], "correct");
        let back: TruthReport = serde_json::from_value(json).expect("deserializes");
        assert_eq!(back, r);
    }

    #[test]
    fn table_has_paper_columns_and_a_mean_row() {
        let truth = kitchen();
        let (g, _) = exact_graph(&truth);
        let exact = eval(&g, &truth);
        let empty = eval(&empty_graph(), &truth);
        let table = truth_table(&[("seed 1".to_owned(), &exact), ("seed 2".to_owned(), &empty)]);
        let lines: Vec<&str> = table.lines().collect();
        assert_eq!(lines.len(), 5, "{table}");
        for col in ["Scene", "Nodes", "Node prec.", "Duplicates", "Edge prec.", "Recall", "Wrong merges"] {
            assert!(lines[0].contains(col), "{col}");
        }
        assert!(lines[1].starts_with("| ---"));
        assert!(lines[3].contains(" - "), "undefined precision shows as -: {}", lines[3]);
        // Mean recall over the two scenes: (1 + 0) / 2; node precision only where defined: 1.
        assert!(lines[4].starts_with("| mean") && lines[4].contains("0.500") && lines[4].contains("1.000"));
        assert!(lines.iter().all(|l| l.chars().count() == lines[0].chars().count()));
        let one = exact.to_string();
        assert!(one.contains("| seed 7") && one.contains("failures: none"), "{one}");
    }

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
}
