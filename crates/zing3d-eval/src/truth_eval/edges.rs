//! Relations judged against the truth (`docs/eval.md`, "Edges"): every kept predicate of the graph,
//! read by meaning through the shared vocabulary ([`PredicateKind`]), is correct when the truth
//! states it (directly, by its converse, or by `resting_on`), else measured on the truth boxes
//! (proximity, contact, above / below), else wrong; viewpoint-dependent predicates and those the truth
//! does not model are not judged.

use std::collections::{BTreeMap, BTreeSet};

use zing3d_graph::{ObjectId, SceneGraph};
use zing3d_vocab::{PredicateKind, converse_predicate, normalize_predicate};

use super::TruthEvalConfig;
use super::matching::Prepared;
use super::report::{EdgeDetail, EdgeVerdict};
use crate::truth::SceneTruth;

/// [`EdgeDetail::canonical`] of the viewpoint-dependent kinds, taken as one: the truth has no
/// viewpoint to judge them from.
const DIRECTIONAL: &str = "directional";

/// What a predicate states, as compared with the truth: its [`PredicateKind`] and its text, which
/// is the kind's canonical predicate, or for a semantic predicate its own words (normalised, a
/// leading "is " dropped), since those are all its meaning.
#[derive(Debug, Clone, PartialEq, Eq, PartialOrd, Ord)]
struct Meaning {
    kind: PredicateKind,
    text: String,
}

impl Meaning {
    fn of(predicate: &str) -> Self {
        match PredicateKind::of(predicate) {
            PredicateKind::Semantic => {
                let p = normalize_predicate(predicate);
                let text = p.strip_prefix("is ").unwrap_or(&p).to_owned();
                Self { kind: PredicateKind::Semantic, text }
            }
            kind => Self::of_kind(kind),
        }
    }

    fn of_kind(kind: PredicateKind) -> Self {
        Self { kind, text: kind.canonical().unwrap_or_default().to_owned() }
    }

    /// The meaning stating the same fact with subject and object swapped: the converse kind
    /// ([`PredicateKind::converse`]), or for a semantic predicate the converse text
    /// ([`converse_predicate`]: itself for the symmetric ones, else none).
    fn converse(&self) -> Option<Self> {
        match self.kind {
            PredicateKind::Semantic => {
                converse_predicate(&self.text).map(|text| Self { kind: PredicateKind::Semantic, text })
            }
            kind => kind.converse().map(Self::of_kind),
        }
    }

    /// As reported in [`EdgeDetail::canonical`]: the text, or [`DIRECTIONAL`] for every
    /// viewpoint-dependent kind.
    fn canonical(&self) -> &str {
        if self.kind.is_directional() { DIRECTIONAL } else { &self.text }
    }
}

/// The truth's facts: its relations and `resting_on` as (subject id, meaning, object id).
fn truth_facts(truth: &SceneTruth) -> BTreeSet<(u32, Meaning, u32)> {
    let mut facts: BTreeSet<(u32, Meaning, u32)> =
        truth.relations.iter().map(|r| (r.subject, Meaning::of(&r.predicate), r.object)).collect();
    for o in &truth.objects {
        if let Some(base) = o.resting_on {
            facts.insert((o.id, Meaning::of_kind(PredicateKind::OnTopOf), base));
        }
    }
    facts
}

/// Step 5 of [`super::evaluate_truth`]: every kept predicate of the graph's relations, in
/// (subject, object, predicate) order, judged between the truth objects its ends stand for
/// (`node_truth`: an index into `prepared` for every correctly labelled node, the others being
/// unmatched ends).
pub(super) fn judge_edges(
    graph: &SceneGraph,
    truth: &SceneTruth,
    prepared: &[Prepared<'_>],
    node_truth: &BTreeMap<ObjectId, usize>,
    cfg: &TruthEvalConfig,
) -> Vec<EdgeDetail> {
    let facts = truth_facts(truth);
    let vocabulary: BTreeSet<String> = facts
        .iter()
        .filter(|(_, m, _)| m.kind == PredicateKind::Semantic)
        .map(|(_, m, _)| m.text.clone())
        .collect();
    let matched = |id: ObjectId| -> Option<usize> { node_truth.get(&id).copied() };
    let mut out = Vec::new();
    for ((s, o), relation) in graph.relations() {
        for (predicate, _) in relation.live_predicates() {
            let meaning = Meaning::of(predicate);
            let (st, ot) = (matched(s), matched(o));
            let verdict = match (st, ot) {
                _ if meaning.kind.is_directional() => EdgeVerdict::Directional,
                (Some(a), Some(b)) if a != b => {
                    judge(&prepared[a], &meaning, &prepared[b], &facts, &vocabulary, cfg)
                }
                _ => EdgeVerdict::Unmatched,
            };
            out.push(EdgeDetail {
                subject: s,
                predicate: predicate.to_owned(),
                object: o,
                canonical: meaning.canonical().to_owned(),
                subject_truth: st.map(|i| prepared[i].object.id),
                object_truth: ot.map(|i| prepared[i].object.id),
                verdict,
            });
        }
    }
    out
}

/// Whether "`a` `meaning` `b`" holds: stated by the truth (directly, or the converse the other way
/// round; proximity and contact are their own converse, so either way round), else for proximity,
/// contact and vertical predicates measured on the truth boxes.
fn judge(
    a: &Prepared<'_>,
    meaning: &Meaning,
    b: &Prepared<'_>,
    facts: &BTreeSet<(u32, Meaning, u32)>,
    vocabulary: &BTreeSet<String>,
    cfg: &TruthEvalConfig,
) -> EdgeVerdict {
    let (ai, bi) = (a.object.id, b.object.id);
    let stated = facts.contains(&(ai, meaning.clone(), bi))
        || meaning.converse().is_some_and(|c| facts.contains(&(bi, c, ai)));
    if stated {
        return EdgeVerdict::Correct;
    }
    let holds = match meaning.kind {
        PredicateKind::Near => a.gravity_box.distance_to_box(&b.gravity_box) <= cfg.near_max_m,
        PredicateKind::Contact => a.gravity_box.distance_to_box(&b.gravity_box) <= cfg.contact_max_m,
        PredicateKind::Above => is_above(a, b, cfg),
        PredicateKind::Below => is_above(b, a, cfg),
        PredicateKind::OnTopOf | PredicateKind::Under | PredicateKind::Inside | PredicateKind::Contains => {
            false
        }
        PredicateKind::Semantic => {
            let p = &meaning.text;
            let known =
                vocabulary.contains(p) || converse_predicate(p).is_some_and(|c| vocabulary.contains(&c));
            if !known {
                return EdgeVerdict::UnknownPredicate;
            }
            false
        }
        PredicateKind::LeftOf | PredicateKind::RightOf | PredicateKind::InFrontOf | PredicateKind::Behind => {
            return EdgeVerdict::Directional;
        }
    };
    if holds { EdgeVerdict::Correct } else { EdgeVerdict::Wrong }
}

/// `a`'s bottom at most `vertical_tolerance_m` below `b`'s top, and their footprints overlap.
fn is_above(a: &Prepared<'_>, b: &Prepared<'_>, cfg: &TruthEvalConfig) -> bool {
    let (a_bottom, _) = a.gravity_box.vertical_interval();
    let (_, b_top) = b.gravity_box.vertical_interval();
    a_bottom >= b_top - cfg.vertical_tolerance_m && a.gravity_box.footprint_overlap_area(&b.gravity_box) > 0.0
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::evaluate_truth;
    use crate::fixtures::{box_cloud, eval, exact_graph, kitchen, node_from};
    use zing3d_graph::CheckStatus;

    #[test]
    fn meanings_fold_synonyms_keep_semantic_text_and_take_directions_as_one() {
        let m = Meaning::of;
        assert_eq!(m("sitting on"), m("On Top Of"));
        assert_eq!((m("is on").kind, m("is on").canonical()), (PredicateKind::OnTopOf, "on top of"));
        assert_eq!(m("beside").canonical(), "next to");
        assert_eq!(m("Is Used  With"), m("used with"));
        assert_eq!(m("is part of").canonical(), "part of");
        for p in ["left of", "to the right of", "in front of", "behind"] {
            assert_eq!(m(p).canonical(), DIRECTIONAL, "{p}");
        }
        assert_eq!(m("on").converse(), Some(m("under")));
        assert_eq!(m("inside").converse(), Some(m("contains")));
        assert_eq!(m("above").converse(), Some(m("below")));
        assert_eq!(m("near").converse(), Some(m("next to")));
        assert_eq!(m("leaning against").converse(), Some(m("touching")));
        assert_eq!(m("used with").converse(), Some(m("used with")));
        assert_eq!(m("part of").converse(), None);
    }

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
}
