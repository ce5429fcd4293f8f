//! Graph nodes to truth objects: each node's overlap with the seen truth objects (cloud points or
//! box intersection), wrong merges, the greedy one-to-one assignment of primary matches, and the
//! verdict of every node and truth object (`docs/eval.md`, "Overlap" and "Matching").

use std::collections::BTreeMap;

use nalgebra::{Point3, Rotation3};
use zing3d_geometry::{Aabb, GravityBox, WorldUp};
use zing3d_graph::{ObjectId, ObjectNode, SceneGraph};

use super::TruthEvalConfig;
use super::labels::{LabelRule, node_accepts, normalize_label};
use super::report::{NodeDetail, NodeVerdict, TruthDetail, TruthShare, TruthStatus, is_correct_object};
use crate::truth::{SceneTruth, TruthObject};

/// Sides of the covered box ([`NodeDetail`] ranking) are floored at this, metres, so flat objects
/// (rugs, pictures) still rank by area.
const MIN_COVER_SIDE_M: f64 = 0.01;
/// Distances to truth boxes within this are equal when attributing a point (f32 rounding, points on
/// a contact face such as a mug's bottom on a table top); the smaller box then wins. Metres.
const TIE_DISTANCE_M: f64 = 0.005;
/// Most truth objects listed per node in [`NodeDetail::covers`].
const MAX_COVERS: usize = 5;

/// A seen truth object with its geometry prepared once.
pub(super) struct Prepared<'a> {
    pub(super) object: &'a TruthObject,
    pub(super) gravity_box: GravityBox,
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

fn finite(x: f64) -> Option<f64> {
    x.is_finite().then_some(x)
}

/// The box's extents along x, y, z, metres.
fn extent_m(b: &Aabb) -> [f64; 3] {
    let e = b.extent();
    [e.x, e.y, e.z]
}

/// [`extent_m`] when all three are finite.
fn finite_extent(b: &Aabb) -> Option<[f64; 3]> {
    Some(extent_m(b)).filter(|e| e.iter().all(|v| v.is_finite()))
}

/// The seen truth objects, in truth order, with their geometry prepared once (`margin_m` grows the
/// pre-filter boxes).
pub(super) fn prepare(truth: &SceneTruth, margin_m: f64) -> Vec<Prepared<'_>> {
    let up = truth.up();
    truth
        .seen_objects()
        .map(|object| {
            let gravity_box = object.obb.to_gravity_box(up);
            Prepared {
                object,
                gravity_box,
                grown: gravity_box.to_aabb().inflated(margin_m),
                volume_m3: object.obb.volume_m3(),
            }
        })
        .collect()
}

/// What matching found: the node and truth details of the report, and the truth object (an index
/// into the prepared list) each correctly labelled node stands for, which the edges are judged by.
pub(super) struct Matching {
    /// Per node, in id order.
    pub(super) node_details: Vec<NodeDetail>,
    /// Per truth object, in truth order.
    pub(super) truth_details: Vec<TruthDetail>,
    /// The truth object of every node that is a real object correctly labelled (`correct`, or a
    /// `duplicate` whose label fits).
    pub(super) node_truth: BTreeMap<ObjectId, usize>,
    /// Seen truth objects with a primary match.
    pub(super) matched: usize,
}

/// Steps 1-4 of [`super::evaluate_truth`]: overlaps, wrong merges, greedy assignment, verdicts.
pub(super) fn match_nodes(
    graph: &SceneGraph,
    truth: &SceneTruth,
    prepared: &[Prepared<'_>],
    margin_m: f64,
    cfg: &TruthEvalConfig,
) -> Matching {
    let up = truth.up();
    let g_from_w = up.gravity_from_world();

    // 1-2. Overlaps and wrong merges.
    let mut evals: Vec<NodeEval<'_>> = graph
        .objects()
        .map(|(id, node)| {
            let from_cloud = !node.cloud().is_empty();
            let mut overlaps = if from_cloud {
                cloud_overlaps(node, prepared, &g_from_w, margin_m)
            } else {
                box_overlaps(node, prepared, up, margin_m)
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
    let mut node_truth: BTreeMap<ObjectId, usize> = BTreeMap::new();
    for (ni, e) in evals.iter().enumerate() {
        let accepts = |o: &&Overlap| node_accepts(e.node, prepared[o.truth].object, cfg.label_rule);
        let primary = primary_of_node.get(&ni).copied();
        // A candidate whose object fits the label; for a node that is not primary, that object has a
        // primary (the greedy pass took another node for it).
        let duplicate_of = e.overlaps.iter().filter(|o| is_candidate(o)).find(accepts).copied();
        // The object holding the largest share of the node (ties: truth order), when the pair is a
        // candidate and the object has a primary: the node mostly lies on an object already found.
        let mostly_on_matched = e
            .overlaps
            .first()
            .filter(|o| is_candidate(o) && primary_of_truth.contains_key(&o.truth))
            .copied();
        let mislabelled_in = e.overlaps.iter().find(|o| is_candidate(o)).copied();
        let (verdict, chosen) = if e.wrong_merge {
            (NodeVerdict::WrongMerge, primary.or_else(|| e.overlaps.first().copied()))
        } else if primary.is_some() {
            (NodeVerdict::Correct, primary)
        } else if duplicate_of.is_some() {
            (NodeVerdict::Duplicate, duplicate_of)
        } else if mostly_on_matched.is_some() {
            // Its label does not fit (else `duplicate_of` would be this very overlap).
            (NodeVerdict::Duplicate, mostly_on_matched)
        } else if mislabelled_in.is_some() {
            (NodeVerdict::Mislabelled, mislabelled_in)
        } else {
            (NodeVerdict::Spurious, None)
        };
        let t = chosen.map(|o| prepared[o.truth].object);
        let label_fits = t.is_some_and(|t| node_accepts(e.node, t, cfg.label_rule));
        let correct_object = is_correct_object(verdict, label_fits);
        let is_primary = primary.is_some();
        let (centroid_error_m, box_iou) = match (is_primary, t) {
            (true, Some(t)) => (
                finite((e.node.centroid() - t.centroid_point()).norm()),
                finite(e.node.bbox().iou(&t.aabb())),
            ),
            _ => (None, None),
        };
        let room_type = e.node.room().and_then(|r| graph.room(r)).map(|r| r.room_type.clone());
        let room_correct = match (correct_object, &room_type, t) {
            (true, Some(rt), Some(t)) => Some(room_of_truth(t).is_some_and(|tr| tr == normalize_label(rt))),
            _ => None,
        };
        if let Some(o) = chosen.filter(|_| correct_object) {
            node_truth.insert(e.id, o.truth);
        }
        node_details.push(NodeDetail {
            node: e.id,
            label: e.node.label().to_owned(),
            verdict,
            truth: t.map(|t| t.id),
            truth_label: t.map(|t| t.label.clone()),
            overlap: chosen.map(|o| o.share),
            primary: is_primary,
            label_fits,
            vote_compatible: t.is_some_and(|t| node_accepts(e.node, t, LabelRule::AnyVote)),
            from_cloud: e.from_cloud,
            centroid_error_m,
            box_iou,
            box_extent_m: finite_extent(e.node.bbox()),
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
        // Non-primary nodes standing for this object with the verdict, and a label that fits or not.
        let nodes_with = |v: NodeVerdict, label_fits: Option<bool>| -> Vec<ObjectId> {
            node_details
                .iter()
                .filter(|d| d.verdict == v && d.truth == Some(object.id) && !d.primary)
                .filter(|d| label_fits.is_none_or(|fits| d.label_fits == fits))
                .map(|d| d.node)
                .collect()
        };
        let merged_into: Vec<ObjectId> =
            evals.iter().filter(|e| idx.is_some_and(|i| e.merged.contains(&i))).map(|e| e.id).collect();
        let primary = idx.and_then(|i| primary_of_truth.get(&i));
        let primary_detail = primary.and_then(|(ni, _)| node_details.get(*ni));
        let mislabelled = nodes_with(NodeVerdict::Mislabelled, None);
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
            duplicates: nodes_with(NodeVerdict::Duplicate, None),
            duplicates_mislabelled: nodes_with(NodeVerdict::Duplicate, Some(false)),
            merged_into,
            mislabelled,
            overlap: primary.map(|(_, o)| o.share),
            centroid_error_m: primary_detail.and_then(|d| d.centroid_error_m),
            box_iou: primary_detail.and_then(|d| d.box_iou),
            box_extent_m: extent_m(&object.aabb()),
            volume_m3: object.obb.volume_m3(),
        });
    }

    let matched = primary_of_truth.len();
    Matching { node_details, truth_details, node_truth, matched }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::EdgeVerdict;
    use crate::fixtures::{
        box_cloud, cloud_of_truth, empty_graph, eval, exact_graph, kitchen, node_from, object, truth_of,
        verdict,
    };
    use crate::{TruthEvalConfig, evaluate_truth};
    use zing3d_geometry::PointCloud;
    use zing3d_graph::{ObjectGeometry, RoomNode};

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
        let line = format!(
            "truth 1 \"dining table\": primary node {} \"table\"; duplicates {} \"coffee table\"\n",
            big.0, small.0
        );
        assert!(text.contains(&line), "{text}");
        assert!(r.node(small).expect("node").label_fits && r.duplicates_mislabelled == 0);
    }

    /// A sofa (accepting "couch") and three nodes on it, as the synthetic scenes show.
    fn sofa_with_three_nodes() -> (SceneTruth, SceneGraph, [ObjectId; 3]) {
        let sofa = object(1, "sofa", &["couch"], [0.0, 0.0, 0.4], [1.0, 0.45, 0.4]);
        let truth = truth_of(vec![sofa.clone()], &[]);
        let mut g = empty_graph();
        let couch = g.insert_object(node_from("couch", cloud_of_truth(&sofa)));
        let chair = g.insert_object(node_from("lounge chair", box_cloud([0.6, 0.0, 0.4], [0.3, 0.4, 0.35])));
        let cushion = g.insert_object(node_from("cushion", box_cloud([-0.5, 0.0, 0.75], [0.25, 0.2, 0.05])));
        (truth, g, [couch, chair, cushion])
    }

    #[test]
    fn extra_nodes_on_a_matched_object_are_duplicates_whatever_their_label() {
        let (truth, g, [couch, chair, cushion]) = sofa_with_three_nodes();
        let r = eval(&g, &truth);
        let d = |id| r.node(id).expect("node");
        assert_eq!(
            (d(couch).verdict, d(couch).primary, d(couch).label_fits),
            (NodeVerdict::Correct, true, true)
        );
        for id in [chair, cushion] {
            assert_eq!(
                (d(id).verdict, d(id).truth, d(id).label_fits),
                (NodeVerdict::Duplicate, Some(1), false)
            );
            assert!(!d(id).is_correct_object() && !d(id).primary, "{r}");
        }
        assert_eq!((r.correct, r.duplicates, r.duplicates_mislabelled, r.mislabelled), (1, 2, 2, 0), "{r}");
        let sofa = r.truth(1).expect("sofa");
        assert_eq!(sofa.status, TruthStatus::Matched);
        assert_eq!(
            (sofa.duplicates.clone(), sofa.duplicates_mislabelled.clone()),
            (vec![chair, cushion], vec![chair, cushion])
        );
        assert!(sofa.mislabelled.is_empty());
        // Node precision as under the earlier rule, which called both extra nodes mislabelled: only the
        // couch is a real object correctly labelled. The distinct precision is the same here.
        assert_eq!((r.node_precision, r.distinct_node_precision), (Some(1.0 / 3.0), Some(1.0 / 3.0)));
        assert!(!r.is_exact());
        let text = r.to_string();
        let line = format!(
            "truth 1 \"sofa\": primary node {} \"couch\"; duplicates {} \"lounge chair\" (label does not fit), \
             {} \"cushion\" (label does not fit)\n",
            couch.0, chair.0, cushion.0
        );
        assert!(text.contains(&line), "{text}");
        assert!(text.contains("duplicates 2 (2 with a label that does not fit)"), "{text}");
        assert!(!text.contains("mislabelled nodes"), "{text}");
        let json = serde_json::to_value(&r).expect("serializes");
        assert_eq!(json["duplicates_mislabelled"], 2);
        assert_eq!(json["node_details"][1]["label_fits"], false);
        assert_eq!(
            json["truth_details"][0]["duplicates_mislabelled"],
            serde_json::json!([chair.0, cushion.0])
        );
    }

    #[test]
    fn chairs_on_a_matched_table_are_its_duplicates_and_their_edges_stay_unjudged() {
        let truth = kitchen();
        let (mut g, ids) = exact_graph(&truth);
        // Two "chair" nodes inside the table's box and a 4 cm slab of its top labelled table.
        let left = g.insert_object(node_from("chair", box_cloud([-0.4, 0.0, 0.4], [0.1, 0.1, 0.3])));
        let right = g.insert_object(node_from("chair", box_cloud([0.4, 0.0, 0.4], [0.1, 0.1, 0.3])));
        let slab = g.insert_object(node_from("table", box_cloud([0.0, 0.0, 0.78], [0.5, 0.3, 0.02])));
        // Would be wrong if judged: the lamp stands 3 m away.
        g.add_relation(left, "next to", ids[3], 1).expect("objects exist");
        let r = eval(&g, &truth);
        for id in [left, right, slab] {
            assert_eq!(verdict(&r, id), NodeVerdict::Duplicate, "{r}");
        }
        let table = r.truth(1).expect("table");
        assert_eq!((table.primary, table.duplicates.clone()), (Some(ids[0]), vec![left, right, slab]));
        assert_eq!(table.duplicates_mislabelled, [left, right]);
        assert!(r.node(slab).expect("node").label_fits);
        assert_eq!(
            (r.nodes, r.correct, r.duplicates, r.duplicates_mislabelled, r.mislabelled),
            (7, 4, 3, 2, 0)
        );
        // Under the earlier rule: 4 correct + the slab, the chairs mislabelled. The same value now.
        assert_eq!(r.node_precision, Some(5.0 / 7.0));
        assert_eq!(r.distinct_node_precision, Some(4.0 / 7.0));
        // A node whose label does not fit is no end of a judged edge, as when it was mislabelled.
        assert_eq!(r.edge_details.len(), 1);
        assert_eq!(r.edge_details[0].verdict, EdgeVerdict::Unmatched, "{r}");
        assert_eq!(r.edge_precision, None);
    }

    #[test]
    fn a_wrong_label_on_an_object_without_primary_stays_mislabelled() {
        // Most of the cushion node lies on the armchair, which no node matches; the rest on the sofa,
        // which the couch matches. The armchair holds the largest share, so the node is mislabelled
        // there, not a duplicate of the sofa.
        let sofa = object(1, "sofa", &["couch"], [0.0, 0.0, 0.4], [1.0, 0.45, 0.4]);
        let armchair = object(2, "armchair", &[], [2.0, 0.0, 0.4], [0.4, 0.4, 0.4]);
        let truth = truth_of(vec![sofa.clone(), armchair], &[]);
        let mut g = empty_graph();
        let couch = g.insert_object(node_from("couch", cloud_of_truth(&sofa)));
        // x from 0.6 to 2.2: 0.45 m on the sofa (to 1.05 with the margin), 0.65 m on the armchair.
        let cushion = g.insert_object(node_from("cushion", box_cloud([1.4, 0.0, 0.4], [0.8, 0.2, 0.2])));
        let r = eval(&g, &truth);
        let d = r.node(cushion).expect("node");
        assert_eq!(d.covers.iter().map(|c| c.truth).collect::<Vec<_>>(), [2, 1], "{d:?}");
        assert!(d.covers.iter().all(|c| c.share >= 0.2), "both are candidates: {d:?}");
        assert_eq!((d.verdict, d.truth, d.label_fits), (NodeVerdict::Mislabelled, Some(2), false), "{r}");
        assert_eq!(verdict(&r, couch), NodeVerdict::Correct);
        assert_eq!((r.duplicates, r.duplicates_mislabelled, r.mislabelled), (0, 0, 1));
        assert_eq!(r.truth(2).map(|t| t.status), Some(TruthStatus::Mislabelled));
        assert_eq!(r.truth(2).map(|t| t.mislabelled.clone()), Some(vec![cushion]));
        assert!(r.truth(1).is_some_and(|t| t.duplicates.is_empty()));
        assert_eq!(r.node_precision, Some(0.5));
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
        assert!(!d.is_correct_object() && !d.label_fits);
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
}
