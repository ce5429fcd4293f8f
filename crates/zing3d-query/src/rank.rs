//! The offline goal ranker: which object a navigation query means, from labels, synonyms,
//! descriptions, colours, functions and the query's constraints, with no network.
//!
//! The query is taken apart by [`crate::parse`]. Every object is scored: label similarity of the
//! object phrase (or, for a function, of the kinds that serve it) to its voted labels (head nouns,
//! synonyms, hypernyms, colours), a little description overlap, and [`CONSTRAINT_WEIGHT`] more for
//! each constraint it meets ([`crate::constraint`]), as much less for each it does not. The answer
//! then keeps to the candidates that meet them all ([`crate::answer`]).

use zing3d_graph::{ObjectId, ObjectNode, SceneGraph};
use zing3d_vocab::{HeadNounSimilarity, LabelSimilarity, description_similarity};

use crate::constraint::{ConstraintCheck, Scene};
pub use crate::parse::{ParsedQuery, parse};

/// Above this label similarity an object is of the kind the phrase names.
pub const MATCH: f64 = 0.8;

/// Objects within this label similarity of the best match are of the kind a phrase names: "table
/// lamp" takes the table lamps (1.0), not the floor lamps (0.9), though both match.
pub const KIND_MARGIN: f64 = 0.05;

/// The least label similarity of the kind a phrase names, given every object's: [`KIND_MARGIN`]
/// below the best, and at least [`MATCH`].
pub fn kind_floor(similarities: impl Iterator<Item = f64>) -> f64 {
    (similarities.fold(0.0, f64::max) - KIND_MARGIN).max(MATCH)
}

/// Whether an object's label names the kind the phrase names ([`label_names_kind`]).
///
/// A label more general than the phrase ("lamp" for "table lamp") names its kind only when no label
/// vote of the node names another kind of it without one naming this one: a node voted "lamp" twice
/// and "beige floor lamp" once is no table lamp.
pub(crate) fn names_a_kind_of(phrase: &str, o: &ObjectNode) -> bool {
    if !label_names_kind(phrase, o.label()) {
        return false;
    }
    let votes: Vec<&str> = o.label_votes().iter().map(|(l, _)| l).collect();
    let another = votes.iter().any(|v| names_another_kind(phrase, v));
    !another || votes.iter().any(|v| label_names_kind(phrase, v) && !less_specific(v, phrase))
}

/// Whether an object is of another kind of the phrase's head: its label names one
/// ([`names_another_kind`]), or its label is more general and its votes name one
/// ([`names_a_kind_of`]).
pub(crate) fn of_another_kind(phrase: &str, o: &ObjectNode) -> bool {
    names_another_kind(phrase, o.label())
        || (label_names_kind(phrase, o.label()) && !names_a_kind_of(phrase, o))
}

/// Whether `label` names another kind of the phrase's head: the same head noun, and neither's
/// modifiers (colours aside) within the other's ("bedside lamp" for "floor lamp").
fn names_another_kind(phrase: &str, label: &str) -> bool {
    let (p, l) = (zing3d_vocab::LabelWords::new(phrase), zing3d_vocab::LabelWords::new(label));
    p.head().is_some() && p.head() == l.head() && !label_names_kind(phrase, label)
}

/// Whether `label` has fewer of the phrase's modifiers than the phrase (colours aside): "lamp" for
/// "table lamp".
fn less_specific(label: &str, phrase: &str) -> bool {
    let (p, l) = (zing3d_vocab::LabelWords::new(phrase), zing3d_vocab::LabelWords::new(label));
    let (pm, lm) = (kind_modifiers(&p.words), kind_modifiers(&l.words));
    pm.iter().any(|w| !lm.contains(w))
}

/// The words before a label's head noun that name a kind: colours are attributes, not kinds (a
/// "green plant" may be the "potted plant").
fn kind_modifiers(words: &[String]) -> Vec<String> {
    words[..words.len().saturating_sub(1)].iter().filter(|x| !is_colour(x)).cloned().collect()
}

/// Whether a label names the kind the phrase names, in other words or at another level of detail
/// (the kind a query with constraints asks for): the same head noun with modifiers one side has all
/// of ("plant" and "potted plant", "mug" and "coffee mug"; a "table lamp" is no "floor lamp";
/// colours aside), or a kind of the phrase's head with every modifier of the phrase (an "armchair"
/// is a "chair", not a "dining chair").
pub fn label_names_kind(phrase: &str, label: &str) -> bool {
    let (p, l) = (zing3d_vocab::LabelWords::new(phrase), zing3d_vocab::LabelWords::new(label));
    let (Some(ph), Some(lh)) = (p.head(), l.head()) else { return false };
    let (pm, lm) = (kind_modifiers(&p.words), kind_modifiers(&l.words));
    let within = |a: &[String], b: &[String]| a.iter().all(|w| b.contains(w));
    if ph == lh {
        within(&pm, &lm) || within(&lm, &pm)
    } else {
        zing3d_vocab::labels::HYPERNYMS.iter().any(|&(s, g)| s == lh && g == ph) && within(&pm, &l.words)
    }
}

/// Whether a word is a colour as the vocabulary reads it: two labels that differ in it and in a
/// known colour clash (the vocabulary's colour table is its own).
fn is_colour(word: &str) -> bool {
    let sim = HeadNounSimilarity;
    ["red", "blue"].iter().any(|c| {
        *c != word
            && sim.similarity(&format!("{word} thing"), &format!("{c} thing"))
                < zing3d_vocab::labels::SAME_HEAD
    })
}

/// Score added for each constraint an object meets (taken away for each it does not): candidates
/// are filtered by the constraints, this orders them and the objects a VLM is shown.
pub const CONSTRAINT_WEIGHT: f64 = 0.5;

/// How well a phrase names an object: the node's label, or its label votes as they were cast (a
/// label one view of several gave, a chair once called a sofa, counts for its share of the votes,
/// not as much as the label).
pub(crate) fn label_similarity(phrase: &str, o: &ObjectNode) -> f64 {
    let sim = HeadNounSimilarity;
    let (mut weighted, mut votes) = (0.0, 0.0);
    for (l, count) in o.label_votes().iter() {
        weighted += f64::from(count) * sim.similarity(phrase, l);
        votes += f64::from(count);
    }
    let voted = if votes > 0.0 { weighted / votes } else { 0.0 };
    sim.similarity(phrase, o.label()).max(voted)
}

/// One object's score for a query, and why.
#[derive(Debug, Clone, PartialEq)]
pub struct Scored {
    /// The object.
    pub id: ObjectId,
    /// Total score.
    pub score: f64,
    /// Label similarity to the object phrase (or 1 for a function's kind).
    pub label: f64,
    /// The score before the constraints: label and description (0: nothing about it fits the query).
    pub base: f64,
    /// Of the kind asked for whatever its label similarity: it serves the function asked for, or its
    /// label names a kind of the object phrase's ("floor lamp" for "lamp").
    pub of_kind: bool,
    /// What counted, in words.
    pub why: Vec<String>,
    /// The query's constraints, each met or not, in the query's order.
    pub checks: Vec<ConstraintCheck>,
    /// How far the object falls short of the constraints it does not meet (see
    /// [`crate::constraint::Verdict`]).
    pub shortfall: f64,
}

impl Scored {
    /// How many of the query's constraints the object does not meet.
    pub fn unmet(&self) -> usize {
        self.checks.iter().filter(|c| !c.met).count()
    }
}

/// Scores every object of the graph for a parsed query, best first.
pub fn rank(graph: &SceneGraph, q: &ParsedQuery) -> Vec<Scored> {
    rank_in(&Scene::new(graph, q), q)
}

/// [`rank`] in a scene already built for the query.
pub fn rank_in(scene: &Scene<'_>, q: &ParsedQuery) -> Vec<Scored> {
    let mut out: Vec<Scored> = scene
        .graph
        .objects()
        .map(|(id, o)| {
            let mut why = Vec::new();
            let mut label = if q.object.is_empty() { 0.0 } else { label_similarity(&q.object, o) };
            if !q.function_kinds.is_empty() {
                let f = q.function_kinds.iter().map(|k| label_similarity(k, o)).fold(0.0, f64::max);
                if f > label {
                    label = f;
                    why.push("serves the function asked for".to_string());
                }
            }
            let of_kind = label >= MATCH && (!q.function_kinds.is_empty() || names_a_kind_of(&q.object, o));
            let mut score = label;
            if label >= MATCH {
                why.push(format!("label {:?} ({label:.2})", o.label()));
            }
            let desc =
                o.descriptions.iter().map(|d| description_similarity(&q.object, d)).fold(0.0, f64::max);
            score += 0.3 * desc;
            let base = score;
            let verdicts = scene.verdicts(id);
            let mut shortfall = 0.0;
            for v in &verdicts {
                if v.check.met {
                    score += CONSTRAINT_WEIGHT;
                    why.push(format!("{}: {}", v.check.constraint, v.check.detail));
                } else {
                    score -= CONSTRAINT_WEIGHT;
                    shortfall += v.shortfall;
                }
            }
            let checks = verdicts.into_iter().map(|v| v.check).collect();
            Scored { id, score, label, base, of_kind, why, checks, shortfall }
        })
        .collect();
    out.sort_by(|a, b| b.score.total_cmp(&a.score).then(a.id.cmp(&b.id)));
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A node of `votes` (label, count), a unit box at `x`.
    fn node(votes: &[(&str, u32)], x: f64) -> ObjectNode {
        use zing3d_geometry::nalgebra::Point3;
        let b = zing3d_geometry::Aabb::new(Point3::new(x, 0.0, 0.0), Point3::new(x + 1.0, 1.0, 1.0));
        let mut n = ObjectNode::new(votes[0].0, zing3d_graph::ObjectGeometry::from_aabb(b));
        n.vote_label(votes[0].0, votes[0].1 - 1);
        for (label, count) in &votes[1..] {
            n.vote_label(label, *count);
        }
        n
    }

    #[test]
    fn a_label_names_a_kind_at_another_level_of_detail_but_not_a_sibling() {
        let o = |label: &str| node(&[(label, 1)], 0.0);
        for (phrase, label) in [
            ("lamp", "floor lamp"),
            ("potted plant", "plant"),
            ("potted plant", "green plant"),
            ("mug", "white coffee mug"),
            ("chair", "armchair"),
            ("sofa", "couch"),
        ] {
            assert!(names_a_kind_of(phrase, &o(label)), "{phrase:?} names {label:?}");
        }
        for (phrase, label) in
            [("table lamp", "floor lamp"), ("dining chair", "armchair"), ("mug", "cup"), ("bed", "sofa")]
        {
            assert!(!names_a_kind_of(phrase, &o(label)), "{phrase:?} does not name {label:?}");
        }
        assert!(is_colour("green") && is_colour("red") && !is_colour("potted") && !is_colour("table"));
        // A node called "lamp" that one view called a floor lamp is no table lamp, but may be a lamp
        // or a floor lamp; another kind of the head, by its label or by its votes.
        let lamp = node(&[("lamp", 2), ("beige floor lamp", 1)], 0.0);
        assert!(!names_a_kind_of("table lamp", &lamp) && of_another_kind("table lamp", &lamp));
        assert!(names_a_kind_of("floor lamp", &lamp) && names_a_kind_of("lamp", &lamp));
        assert!(!of_another_kind("floor lamp", &lamp) && !of_another_kind("lamp", &lamp));
        assert!(
            of_another_kind("floor lamp", &o("bedside lamp")) && !of_another_kind("floor lamp", &o("sofa"))
        );
        assert!(names_a_kind_of("table lamp", &node(&[("lamp", 2), ("table lamp", 1)], 0.0)));
    }

    #[test]
    fn a_label_one_view_of_several_gave_counts_for_its_share_of_the_votes() {
        let mut g = SceneGraph::new(zing3d_graph::GraphConfig::default()).expect("graph");
        // An armchair the VLM once called a sofa, and a sofa under three names.
        let chair = g.insert_object(node(&[("easy chair", 1), ("lounge chair", 1), ("sofa", 1)], 0.0));
        let sofa = g.insert_object(node(&[("fabric sofa", 1), ("brown couch", 1), ("sofa", 1)], 3.0));
        let ranked = rank(&g, &parse("go near the sofa", &[]));
        assert_eq!(ranked[0].id, sofa, "{ranked:?}");
        let chair_score = ranked.iter().find(|s| s.id == chair).expect("scored");
        assert!(chair_score.label < MATCH, "{chair_score:?}");
        // A label voted by most views still matches.
        let mut g = SceneGraph::new(zing3d_graph::GraphConfig::default()).expect("graph");
        let couch = g.insert_object(node(&[("couch", 3), ("armchair", 1)], 0.0));
        let ranked = rank(&g, &parse("go near the sofa", &[]));
        assert!(ranked[0].id == couch && ranked[0].label >= MATCH, "{ranked:?}");
    }
}
