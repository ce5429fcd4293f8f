//! The report of [`super::evaluate_truth`]: verdicts and details per node, truth object and edge,
//! the metrics, the text `Display` prints (Table I, counts, failure cases) and [`truth_table`], the
//! paper's Table I over several scenes.

use std::fmt::{self, Write as _};

use serde::{Deserialize, Serialize};
use zing3d_graph::ObjectId;

use super::TruthEvalConfig;
use super::rooms::RoomDetail;

/// Most entries of each failure list that `Display` prints.
const MAX_LISTED: usize = 10;
/// Most entries of the worst-box-IoU failure list that `Display` prints.
const MAX_LISTED_IOU: usize = 5;
/// A primary match whose box IoU is under this is listed as a failure ("worst box IoU"): 0.5 is the
/// usual least IoU for a detection to count (PASCAL VOC), and an exact graph lists none.
pub(super) const POOR_BOX_IOU: f64 = 0.5;

/// How one graph node fares against the truth.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum NodeVerdict {
    /// The primary match of a truth object, label compatible, not a wrong merge.
    Correct,
    /// An extra node on a truth object whose primary match is another node: a match candidate of
    /// that object whose label fits it, or else a node whose largest share lies in it (whatever its
    /// label; [`NodeDetail::label_fits`] tells the two apart).
    Duplicate,
    /// Covers two or more truth objects named by its label votes (see `docs/eval.md`), whether or not
    /// it is a primary match.
    WrongMerge,
    /// Lies in a truth object (a match candidate by overlap) but no such object accepts its label, and
    /// the object holding its largest share has no primary match (else it is a duplicate).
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

    /// Whether the node stands for a truth object it was matched to or duplicates (`correct` or
    /// `duplicate`), whatever its label. Whether it is also *correctly labelled* is
    /// [`NodeDetail::is_correct_object`].
    pub fn is_found_object(&self) -> bool {
        matches!(self, Self::Correct | Self::Duplicate)
    }
}

/// Whether a node with this verdict and label fit is a real object correctly labelled: `correct`, or
/// `duplicate` with a fitting label. Counts for [`TruthReport::node_precision`], room precision and
/// the ends of judged edges.
pub(super) fn is_correct_object(verdict: NodeVerdict, label_fits: bool) -> bool {
    verdict.is_found_object() && label_fits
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
    /// The truth object it stands for: its primary match, else the object it duplicates, else (a
    /// mislabelled node) its first candidate by share, else (a wrong merge) the object holding most of
    /// it; `None` for a spurious node.
    pub truth: Option<u32>,
    /// That truth object's label.
    pub truth_label: Option<String>,
    /// Its share in that truth object ([`TruthShare::share`]).
    pub overlap: Option<f64>,
    /// Whether the node is the primary match of `truth`.
    pub primary: bool,
    /// Whether `truth` accepts the node's label under the config's [`LabelRule`](super::LabelRule):
    /// always for `correct` nodes, for a `duplicate` when its label fits the object it duplicates
    /// (false when it is a duplicate only because most of it lies on a matched object), never for
    /// `mislabelled` and `spurious` nodes; for a `wrong_merge`, whether its `truth` accepts its label.
    pub label_fits: bool,
    /// Whether any of its label votes (winner or not) names `truth`.
    pub vote_compatible: bool,
    /// Whether the node's overlap was measured on its cloud (else on its box).
    pub from_cloud: bool,
    /// `|node centroid - truth centroid|`, metres (primary matches only).
    pub centroid_error_m: Option<f64>,
    /// IoU of the node's and the truth's axis-aligned boxes (primary matches only).
    pub box_iou: Option<f64>,
    /// Extents of the node's axis-aligned box along world x, y, z, metres (`None` when not finite).
    pub box_extent_m: Option<[f64; 3]>,
    /// Room type of the room node it hangs under, if any.
    pub room_type: Option<String>,
    /// Whether `room_type` is the truth object's room type (correct nodes and duplicates whose label
    /// fits, with a room).
    pub room_correct: Option<bool>,
    /// The truth objects it overlaps, largest share first (at most 5).
    pub covers: Vec<TruthShare>,
}

impl NodeDetail {
    /// Whether the node is a real object correctly labelled: `correct`, or a `duplicate` whose label
    /// fits ([`Self::label_fits`]). These count for [`TruthReport::node_precision`].
    pub fn is_correct_object(&self) -> bool {
        is_correct_object(self.verdict, self.label_fits)
    }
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
    /// Duplicate nodes on it, whatever their label.
    pub duplicates: Vec<ObjectId>,
    /// Of `duplicates`, those whose label does not fit it ([`NodeDetail::label_fits`] false).
    #[serde(default)]
    pub duplicates_mislabelled: Vec<ObjectId>,
    /// Wrong-merge nodes covering it (primary included when it is one).
    pub merged_into: Vec<ObjectId>,
    /// Mislabelled nodes lying in it (verdict `mislabelled`; duplicates are not listed here).
    pub mislabelled: Vec<ObjectId>,
    /// The primary's share in it.
    pub overlap: Option<f64>,
    /// The primary's centroid error, metres.
    pub centroid_error_m: Option<f64>,
    /// The primary's box IoU.
    pub box_iou: Option<f64>,
    /// Extents of its axis-aligned box (`aabb_min`, `aabb_max`) along world x, y, z, metres.
    pub box_extent_m: [f64; 3],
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
    /// An end is not a correct node or a duplicate whose label fits, or both ends stand for one truth
    /// object: not judged.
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

/// The result of [`evaluate_truth`](super::evaluate_truth). Every ratio is `None` (JSON `null`) when its denominator is 0;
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
    /// Nodes with verdict `duplicate`, whatever their label.
    pub duplicates: usize,
    /// Of `duplicates`, those whose label does not fit the object they duplicate
    /// ([`NodeDetail::label_fits`] false): extra nodes on an object already found, named otherwise.
    #[serde(default)]
    pub duplicates_mislabelled: usize,
    /// Nodes with verdict `wrong_merge`.
    pub wrong_merges: usize,
    /// Nodes with verdict `mislabelled`.
    pub mislabelled: usize,
    /// Nodes with verdict `spurious`.
    pub spurious: usize,
    /// `(correct + duplicates - duplicates_mislabelled) / nodes`: the paper's node precision, a node
    /// being right when it is a real object correctly labelled (duplicates whose label fits count;
    /// they are counted in `duplicates` as well).
    pub node_precision: Option<f64>,
    /// `correct / nodes`: precision of distinct nodes (duplicates count as wrong).
    pub distinct_node_precision: Option<f64>,
    /// `matched / truth_objects_seen`.
    pub recall: Option<f64>,
    /// `nodes / truth_objects_seen`.
    pub object_count_ratio: Option<f64>,
    /// Correct nodes and duplicates whose label fits, with a room.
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
    /// Rooms in the graph (with a region, an extent or neither; as `room_nodes`).
    #[serde(default)]
    pub room_count: usize,
    /// Rooms in the truth (as `truth_rooms`).
    #[serde(default)]
    pub truth_room_count: usize,
    /// Truth rooms matched to a graph room (polygon IoU above 0 in the optimal one-to-one assignment).
    #[serde(default)]
    pub rooms_matched: usize,
    /// Median over truth rooms of the polygon IoU of the footprint of the graph room matched to each
    /// (0 for a truth room left unmatched); `None` when no graph room has a footprint (a region or an
    /// extent) or the truth has no rooms.
    #[serde(default)]
    pub room_iou_median: Option<f64>,
    /// Share of matched rooms whose room types agree (`normalize_room_type`).
    #[serde(default)]
    pub room_type_precision: Option<f64>,
    /// Share of primary matches whose graph room is the room matched to their truth object's room;
    /// `None` without primary matches or when `room_iou_median` is.
    #[serde(default)]
    pub object_in_room_accuracy: Option<f64>,
    /// Doorways in the graph.
    #[serde(default)]
    pub doorway_count: usize,
    /// Doorways in the truth.
    #[serde(default)]
    pub truth_doorway_count: usize,
    /// Graph doorways matched one-to-one to truth doorways within `doorway_max_m` across up.
    #[serde(default)]
    pub doorways_matched: usize,
    /// `doorways_matched / doorway_count`.
    #[serde(default)]
    pub doorway_precision: Option<f64>,
    /// `doorways_matched / truth_doorway_count`.
    #[serde(default)]
    pub doorway_recall: Option<f64>,
    /// Share of matched doorways that join the graph rooms matched to the truth doorway's two rooms.
    #[serde(default)]
    pub doorway_rooms_correct: Option<f64>,
    /// Storeys in the graph: the floor heights of its room regions along up, clustered within
    /// `storey_gap_m` (0 without regions).
    #[serde(default)]
    pub floors: usize,
    /// Storeys in the truth ([`SceneTruth::num_floors`](crate::SceneTruth::num_floors)).
    #[serde(default)]
    pub truth_floors: usize,
    /// Stairs in the graph's floor layer.
    #[serde(default)]
    pub stairs: usize,
    /// Stairs in the truth.
    #[serde(default)]
    pub truth_stairs: usize,
    /// Graph stairs matched one to one to truth stairs between the same storeys, foot and head each
    /// within 1 m of the truth's landings.
    #[serde(default)]
    pub stairs_matched: usize,
    /// How the truth's open-plan spaces (rooms joined by an open opening) were scored: `None` when
    /// it has none; `Some(true)` when each was read as one room (the graph mapped it as one), `Some(false)`
    /// when as its rooms: the reading with the higher mean room IoU.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub open_plan_joined: Option<bool>,
    /// Graph objects marked removed (evidence of absence); the other metrics score the graph
    /// without them.
    #[serde(default)]
    pub removed_nodes: usize,
    /// Of the removed nodes that vacate no moved object's old place, the share that stood where the
    /// truth's `changes` took an object away (within 0.5 m of its former centre); `None` without any.
    #[serde(default)]
    pub removed_precision: Option<f64>,
    /// Of the truth's removed objects, the share whose former place holds a removed node; `None`
    /// when the truth removed none.
    #[serde(default)]
    pub removed_recall: Option<f64>,
    /// Removed nodes at a moved object's old place (right as absence; scored as moves when linked).
    #[serde(default)]
    pub vacated_moved: usize,
    /// Removed nodes lying on an object the truth still has, unchanged, in place.
    #[serde(default)]
    pub false_removals: usize,
    /// Moves the graph linked (`moved_to`).
    #[serde(default)]
    pub moved_links: usize,
    /// Of the linked moves, the share whose old and new nodes lie within 0.5 m of one moved
    /// object's former and new centres; `None` without links.
    #[serde(default)]
    pub moved_precision: Option<f64>,
    /// Of the truth's moved objects, the share with a right link; `None` when none moved.
    #[serde(default)]
    pub moved_recall: Option<f64>,
    /// Nodes marked added (appeared between visits).
    #[serde(default)]
    pub added_nodes: usize,
    /// Of the nodes marked added, the share within 0.5 m of an added object; `None` without any.
    #[serde(default)]
    pub added_precision: Option<f64>,
    /// Of the truth's added objects, the share with a node marked added; `None` when none was.
    #[serde(default)]
    pub added_recall: Option<f64>,
    /// The simulator's own chunk precision (`sim_report.json`), set by the caller.
    pub sim_chunk_precision: Option<f64>,
    /// Per node, in id order.
    pub node_details: Vec<NodeDetail>,
    /// Per truth object, in truth order.
    pub truth_details: Vec<TruthDetail>,
    /// Per kept edge predicate, in (subject, object, predicate) order.
    pub edge_details: Vec<EdgeDetail>,
    /// Per truth room, in truth order: the graph room matched to it.
    #[serde(default)]
    pub room_details: Vec<RoomDetail>,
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
    listed_at_most(f, title, items, MAX_LISTED, show)
}

/// A failure list: its title and count, then at most `limit` entries.
fn listed_at_most<T>(
    f: &mut fmt::Formatter<'_>,
    title: &str,
    items: &[T],
    limit: usize,
    show: impl Fn(&T) -> String,
) -> fmt::Result {
    if items.is_empty() {
        return Ok(());
    }
    writeln!(f, "  {title} ({}):", items.len())?;
    for item in items.iter().take(limit) {
        writeln!(f, "    {}", show(item))?;
    }
    if items.len() > limit {
        writeln!(f, "    ... and {} more", items.len() - limit)?;
    }
    Ok(())
}

/// `1.69 x 0.54 x 1.28 m`.
fn extent_text(e: &[f64; 3]) -> String {
    format!("{:.2} x {:.2} x {:.2} m", e[0], e[1], e[2])
}

impl TruthReport {
    /// The "Rooms" block of `Display`: rooms, doorways, storeys.
    fn fmt_rooms(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        writeln!(
            f,
            "rooms: {} in the graph for {} true, {} matched: IoU median {}, room type precision {}, \
             objects in their room {}",
            self.room_count,
            self.truth_room_count,
            self.rooms_matched,
            opt3(self.room_iou_median),
            opt3(self.room_type_precision),
            opt3(self.object_in_room_accuracy)
        )?;
        writeln!(
            f,
            "doorways: {} in the graph for {} true, {} matched within {:.2} m: precision {}, recall {}, \
             joining the matched rooms {}",
            self.doorway_count,
            self.truth_doorway_count,
            self.doorways_matched,
            self.config.doorway_max_m,
            opt3(self.doorway_precision),
            opt3(self.doorway_recall),
            opt3(self.doorway_rooms_correct)
        )?;
        if let Some(joined) = self.open_plan_joined {
            let reading = if joined { "one room each" } else { "their rooms" };
            writeln!(f, "open-plan spaces scored as {reading} (the better reading of the graph)")?;
        }
        writeln!(
            f,
            "floors: {} in the graph for {} true; stairs: {} in the graph for {} true, {} matched",
            self.floors, self.truth_floors, self.stairs, self.truth_stairs, self.stairs_matched
        )?;
        if self.removed_nodes > 0 || self.removed_recall.is_some() || self.moved_recall.is_some() {
            writeln!(
                f,
                "changes: {} nodes marked removed ({} at a moved object's old place), removed precision {}, \
                 recall {}, false removals {}; {} moves linked, precision {}, recall {}; {} nodes marked \
                 added, precision {}, recall {}",
                self.removed_nodes,
                self.vacated_moved,
                opt3(self.removed_precision),
                opt3(self.removed_recall),
                self.false_removals,
                self.moved_links,
                opt3(self.moved_precision),
                opt3(self.moved_recall),
                self.added_nodes,
                opt3(self.added_precision),
                opt3(self.added_recall)
            )?;
        }
        Ok(())
    }
}

impl fmt::Display for TruthReport {
    /// The one-row table of [`truth_table`], the counts, and the failure cases that explain a
    /// shortfall (duplicated objects with every duplicate, wrong merges, missed objects largest first,
    /// mislabelled and spurious nodes, primary matches with the worst box IoU, wrong edges).
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&truth_table(&[(format!("seed {}", self.seed), self)]))?;
        writeln!(
            f,
            "nodes {}: correct {}, duplicates {} ({} with a label that does not fit), wrong merges {}, \
             mislabelled {}, spurious {}; distinct node precision {}",
            self.nodes,
            self.correct,
            self.duplicates,
            self.duplicates_mislabelled,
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
        self.fmt_rooms(f)?;
        let node_label = |id: ObjectId| self.node(id).map_or_else(String::new, |d| d.label.clone());
        // `12 "couch"`, with `(label does not fit)` after a duplicate whose label does not fit.
        let node_named = |id: ObjectId| {
            let fit = if self.node(id).is_some_and(|d| !d.label_fits) { " (label does not fit)" } else { "" };
            format!("{} {:?}{fit}", id.0, node_label(id))
        };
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
        let mut poor_boxes: Vec<(&NodeDetail, f64)> = self
            .node_details
            .iter()
            .filter(|d| d.primary)
            .filter_map(|d| d.box_iou.filter(|iou| *iou < POOR_BOX_IOU).map(|iou| (d, iou)))
            .collect();
        poor_boxes.sort_by(|(a, ia), (b, ib)| ia.total_cmp(ib).then(a.node.cmp(&b.node)));
        let wrong_edges: Vec<&EdgeDetail> =
            self.edge_details.iter().filter(|e| e.verdict == EdgeVerdict::Wrong).collect();
        if duplicated.is_empty()
            && merges.is_empty()
            && missed.is_empty()
            && mislabelled.is_empty()
            && spurious.is_empty()
            && poor_boxes.is_empty()
            && wrong_edges.is_empty()
        {
            return writeln!(f, "failures: none");
        }
        writeln!(f, "failures:")?;
        listed(f, "duplicated truth objects", &duplicated, |t| {
            format!(
                "truth {} {:?}: primary node {}; duplicates {}",
                t.id,
                t.label,
                t.primary.map_or_else(|| "-".to_owned(), node_named),
                t.duplicates.iter().map(|&id| node_named(id)).collect::<Vec<_>>().join(", ")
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
        let poor_title = format!("worst box IoU, primary matches under {POOR_BOX_IOU}");
        listed_at_most(f, &poor_title, &poor_boxes, MAX_LISTED_IOU, |(d, iou)| {
            let truth = d.truth.and_then(|t| self.truth(t));
            format!(
                "truth {} {:?}: node {} {:?} box IoU {iou:.2}, node {} vs truth {}",
                d.truth.map_or_else(|| "-".to_owned(), |t| t.to_string()),
                d.truth_label.as_deref().unwrap_or(""),
                d.node.0,
                d.label,
                d.box_extent_m.as_ref().map_or_else(|| "-".to_owned(), extent_text),
                truth.map_or_else(|| "-".to_owned(), |t| extent_text(&t.box_extent_m))
            )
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
mod tests;
