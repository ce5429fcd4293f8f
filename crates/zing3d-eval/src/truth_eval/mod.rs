//! Evaluation against exact synthetic ground truth (`truth.json`): node matching by 3D overlap and
//! label, node precision, duplicates, wrong merges, recall, rooms, edges and geometric errors.
//!
//! The rules are defined in `docs/eval.md` ("Scene truth"); the doc comments here say the same in
//! brief. One module per job: [`labels`] (which names fit a truth object), [`matching`] (graph
//! nodes to truth objects, verdicts), [`edges`] (relations judged against the truth), [`rooms`]
//! (rooms, doorways and storeys against the truth's), [`report`] (the report's types, its text and
//! the Table-I table). This module holds the thresholds and
//! [`evaluate_truth`], which runs the jobs in order and counts the metrics.

mod changes;
mod edges;
mod labels;
mod matching;
mod report;
mod rooms;

use serde::{Deserialize, Serialize};
use zing3d_graph::SceneGraph;

use crate::truth::SceneTruth;

pub use labels::{LabelRule, head_noun, labels_compatible, normalize_label, singular};
pub use report::{
    EdgeDetail, EdgeVerdict, NodeDetail, NodeVerdict, TruthDetail, TruthReport, TruthShare, TruthStatus,
    truth_table,
};
pub use rooms::RoomDetail;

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

/// Default [`TruthEvalConfig::doorway_max_m`]: a graph doorway finds a truth doorway at most 0.5 m
/// away across up (about half a door's width: the segmentation's narrowest passage lies within the
/// opening).
pub const DEFAULT_DOORWAY_MAX_M: f64 = 0.5;
/// Default [`TruthEvalConfig::storey_gap_m`]: room floors more than 1.5 m apart along up are on two
/// storeys (a storey is 2.5 m or more; split levels and steps are less).
pub const DEFAULT_STOREY_GAP_M: f64 = 1.5;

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
    /// A graph doorway matches a truth doorway at most this far away across up, metres.
    /// Default [`DEFAULT_DOORWAY_MAX_M`].
    pub doorway_max_m: f64,
    /// Room floors further apart than this along up are on different storeys (graph storeys are
    /// counted so, and rooms on two storeys do not overlap), metres. Default [`DEFAULT_STOREY_GAP_M`].
    pub storey_gap_m: f64,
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
            doorway_max_m: DEFAULT_DOORWAY_MAX_M,
            storey_gap_m: DEFAULT_STOREY_GAP_M,
        }
    }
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
///    test) whose truth object accepts the node's label ([`LabelRule`],
///    [`TruthObject::accepts_label`](crate::TruthObject::accepts_label)).
///    They are taken greedily by covered volume, then share, clean nodes before wrong merges, node id,
///    truth order; each node and each truth object is used once. The pair taken is the primary match.
/// 4. **Verdicts.** Wrong merge, else correct (primary), else duplicate with a fitting label (a
///    candidate whose object is taken), else duplicate whose label does not fit (the object holding
///    the node's largest share is a candidate and has a primary: the node mostly lies on an object
///    already found), else mislabelled (share or centroid test passes with an object that rejects
///    the label), else spurious. [`NodeDetail::label_fits`] tells the two kinds of duplicate apart;
///    `node_precision` counts only the first.
/// 5. **Rooms, edges, errors** as the [`TruthReport`] fields say.
/// 6. **Room layer.** Graph rooms and truth rooms matched one-to-one by polygon IoU of their footprints
///    across up (an optimal assignment); doorways matched within `doorway_max_m`; objects in their
///    rooms, room types and storeys ([`TruthReport::room_iou_median`] and the fields after it).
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
    let margin_m = cfg.box_margin_m.max(0.0);
    let prepared = matching::prepare(truth, margin_m);
    // 0. Objects marked removed are scored as changes, not as objects of the scene (queries skip
    // them too).
    let change_scores = changes::score_changes(graph, truth, margin_m);
    let present;
    let graph = if change_scores.removed_nodes > 0 {
        let mut g = graph.clone();
        let gone: Vec<_> = g.objects().filter(|(_, o)| o.removed.is_some()).map(|(id, _)| id).collect();
        for id in gone {
            g.remove_object(id);
        }
        present = g;
        &present
    } else {
        graph
    };

    // 1-4. Overlaps, wrong merges, assignment, verdicts.
    let matching::Matching { node_details, truth_details, node_truth, matched } =
        matching::match_nodes(graph, truth, &prepared, margin_m, cfg);

    // 5. Edges.
    let edge_details = edges::judge_edges(graph, truth, &prepared, &node_truth, cfg);

    // 6. Rooms, doorways, storeys.
    let rooms = rooms::score_rooms(graph, truth, &node_details, cfg);

    let count = |v: NodeVerdict| node_details.iter().filter(|d| d.verdict == v).count();
    let correct = count(NodeVerdict::Correct);
    let duplicates = count(NodeVerdict::Duplicate);
    let duplicates_mislabelled =
        node_details.iter().filter(|d| d.verdict == NodeVerdict::Duplicate && !d.label_fits).count();
    let nodes = node_details.len();
    let seen = prepared.len();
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
        duplicates_mislabelled,
        wrong_merges: count(NodeVerdict::WrongMerge),
        mislabelled: count(NodeVerdict::Mislabelled),
        spurious: count(NodeVerdict::Spurious),
        // Correct nodes and duplicates whose label fits: a wrong name is not rewarded.
        node_precision: ratio(correct + duplicates - duplicates_mislabelled, nodes),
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
        room_count: rooms.room_count,
        truth_room_count: rooms.truth_room_count,
        rooms_matched: rooms.rooms_matched,
        room_iou_median: rooms.room_iou_median,
        room_type_precision: rooms.room_type_precision,
        object_in_room_accuracy: rooms.object_in_room_accuracy,
        doorway_count: rooms.doorway_count,
        truth_doorway_count: rooms.truth_doorway_count,
        doorways_matched: rooms.doorways_matched,
        doorway_precision: rooms.doorway_precision,
        doorway_recall: rooms.doorway_recall,
        doorway_rooms_correct: rooms.doorway_rooms_correct,
        floors: rooms.floors,
        truth_floors: rooms.truth_floors,
        stairs: rooms.stairs,
        truth_stairs: rooms.truth_stairs,
        stairs_matched: rooms.stairs_matched,
        open_plan_joined: rooms.open_plan_joined,
        removed_nodes: change_scores.removed_nodes,
        removed_precision: change_scores.removed_precision,
        removed_recall: change_scores.removed_recall,
        vacated_moved: change_scores.vacated_moved,
        false_removals: change_scores.false_removals,
        moved_links: change_scores.moved_links,
        moved_precision: change_scores.moved_precision,
        moved_recall: change_scores.moved_recall,
        added_nodes: change_scores.added_nodes,
        added_precision: change_scores.added_precision,
        added_recall: change_scores.added_recall,
        sim_chunk_precision: None,
        node_details,
        truth_details,
        edge_details,
        room_details: rooms.room_details,
    }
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::fixtures::{box_cloud, empty_graph, eval, exact_graph, kitchen, node_from};
    use zing3d_graph::ObjectId;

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
}
