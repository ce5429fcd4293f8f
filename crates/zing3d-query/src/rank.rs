//! The offline goal ranker: which object a navigation query means, from labels, synonyms,
//! descriptions, colours, rooms, relations and functions, with no network.
//!
//! A query is read as `[verb] [nearest] <object phrase> [<relation> <anchor phrase>] [in the <room>]`
//! ("go to the mug on the kitchen table", "the nearest sink", "the lamp in the bedroom") or as a
//! function ("somewhere to sit", "something to drink from"). Every object is scored: label similarity
//! of the object phrase to its voted labels (head nouns, synonyms, hypernyms, colours), a little
//! description overlap, a room bonus or penalty, and a bonus when it is related to (or near) an object
//! matching the anchor.

use zing3d_graph::{ObjectId, ObjectNode, SceneGraph};
use zing3d_vocab::{HeadNounSimilarity, LabelSimilarity, description_similarity};

/// Leading words that only say "go there".
const VERBS: &[&str] = &[
    "take me to",
    "bring me to",
    "navigate to",
    "go near",
    "go next to",
    "go to",
    "walk to",
    "move to",
    "head to",
    "drive to",
    "find",
    "approach",
    "where is",
    "locate",
    "go",
    "reach",
    "visit",
];

/// Relation phrases between the object and an anchor, longest first.
const RELATIONS: &[&str] = &[
    " on top of the ",
    " next to the ",
    " in front of the ",
    " beside the ",
    " near the ",
    " under the ",
    " on the ",
    " by the ",
    " inside the ",
    " in the ",
    " next to ",
    " near ",
    " on ",
];

/// Functions and the kinds that serve them.
const FUNCTIONS: &[(&[&str], &[&str])] = &[
    (&["sit", "seat"], &["chair", "sofa", "armchair", "stool", "bench", "couch"]),
    (&["drink"], &["mug", "cup", "glass", "bottle", "tumbler"]),
    (&["sleep", "lie down", "nap"], &["bed", "sofa"]),
    (&["wash", "rinse"], &["sink", "washbasin", "bathtub"]),
    (&["cook", "heat"], &["stove", "oven", "microwave", "kettle"]),
    (&["watch"], &["tv", "television", "monitor"]),
    (&["work", "write"], &["desk", "table"]),
    (&["read"], &["bookshelf", "books", "table lamp"]),
    (&["throw", "rubbish", "trash"], &["trash can", "bin"]),
    (&["cold", "chill", "fridge"], &["refrigerator"]),
];

/// Above this label similarity an object is of the kind the phrase names.
pub const MATCH: f64 = 0.8;

/// A query taken apart.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct ParsedQuery {
    /// The object phrase ("red mug").
    pub object: String,
    /// The anchor of a relation ("kitchen table"), with its relation words ("on").
    pub anchor: Option<(String, String)>,
    /// A room type named ("bedroom").
    pub room: Option<String>,
    /// "nearest" / "closest".
    pub nearest: bool,
    /// Kinds that serve a named function.
    pub function_kinds: Vec<&'static str>,
}

/// Takes a query apart, knowing the graph's room types.
pub fn parse(query: &str, room_types: &[String]) -> ParsedQuery {
    let mut q: String = query
        .to_lowercase()
        .chars()
        .map(|c| if c.is_alphanumeric() || c == ' ' || c == '-' { c } else { ' ' })
        .collect();
    q = format!(" {} ", q.split_whitespace().collect::<Vec<_>>().join(" "));
    let mut out = ParsedQuery::default();
    for v in VERBS {
        let v = format!(" {v} ");
        if q.starts_with(&v) {
            q = format!(" {}", &q[v.len()..]);
            break;
        }
    }
    for w in [" nearest ", " closest "] {
        if q.contains(w) {
            out.nearest = true;
            q = q.replace(w, " ");
        }
    }
    // "in the <room>" at the end, for a room type the graph has (longest first).
    let mut rooms: Vec<&String> = room_types.iter().collect();
    rooms.sort_by_key(|r| std::cmp::Reverse(r.len()));
    for r in rooms {
        for prep in [" in the ", " in "] {
            let tail = format!("{prep}{r} ");
            if q.ends_with(&tail) {
                out.room = Some(r.clone());
                q = format!("{} ", &q[..q.len() - tail.len()]);
            }
        }
    }
    for (words, kinds) in FUNCTIONS {
        if words.iter().any(|w| q.contains(&format!(" {w} ")) || q.contains(&format!(" {w}")))
            && (q.contains(" somewhere ")
                || q.contains(" something ")
                || q.contains(" to ")
                || q.contains(" a place "))
        {
            out.function_kinds = kinds.to_vec();
        }
    }
    for rel in RELATIONS {
        if let Some(pos) = q.find(rel) {
            let (head, tail) = (&q[..pos], &q[pos + rel.len()..]);
            if !head.trim().is_empty() && !tail.trim().is_empty() {
                out.anchor = Some((strip_articles(tail), rel.trim().to_string()));
                q = format!(" {head} ");
                break;
            }
        }
    }
    out.object = strip_articles(&q);
    out
}

fn strip_articles(s: &str) -> String {
    s.split_whitespace()
        .filter(|w| !["the", "a", "an", "some", "my", "that", "this", "please", "me"].contains(w))
        .collect::<Vec<_>>()
        .join(" ")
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
    /// What counted, in words.
    pub why: Vec<String>,
}

/// Scores every object of the graph for a parsed query, best first.
pub fn rank(graph: &SceneGraph, q: &ParsedQuery) -> Vec<Scored> {
    let sim = HeadNounSimilarity;
    // The node's label, or its label votes as they were cast: a label one view of several gave (a
    // chair once called a sofa) counts for its share of the votes, not as much as the label.
    let label_sim = |phrase: &str, o: &ObjectNode| {
        let (mut weighted, mut votes) = (0.0, 0.0);
        for (l, count) in o.label_votes().iter() {
            weighted += f64::from(count) * sim.similarity(phrase, l);
            votes += f64::from(count);
        }
        let voted = if votes > 0.0 { weighted / votes } else { 0.0 };
        sim.similarity(phrase, o.label()).max(voted)
    };
    let anchors: Vec<ObjectId> = match &q.anchor {
        Some((a, _)) => graph.objects().filter(|(_, o)| label_sim(a, o) >= MATCH).map(|(id, _)| id).collect(),
        None => Vec::new(),
    };
    let mut out: Vec<Scored> = graph
        .objects()
        .map(|(id, o)| {
            let mut why = Vec::new();
            let mut label = if q.object.is_empty() { 0.0 } else { label_sim(&q.object, o) };
            if !q.function_kinds.is_empty() {
                let f = q.function_kinds.iter().map(|k| label_sim(k, o)).fold(0.0, f64::max);
                if f > label {
                    label = f;
                    why.push("serves the function asked for".to_string());
                }
            }
            let mut score = label;
            if label >= MATCH {
                why.push(format!("label {:?} ({label:.2})", o.label()));
            }
            let desc =
                o.descriptions.iter().map(|d| description_similarity(&q.object, d)).fold(0.0, f64::max);
            score += 0.3 * desc;
            if let Some(room) = &q.room {
                let in_room = o.room().and_then(|r| graph.room(r)).is_some_and(|r| {
                    r.room_type.contains(room.as_str()) || room.contains(r.room_type.as_str())
                });
                score += if in_room { 0.5 } else { -0.5 };
                if in_room {
                    why.push(format!("in the {room}"));
                }
            }
            if !anchors.is_empty() {
                let related = anchors.iter().any(|a| {
                    *a != id && (graph.relation(id, *a).is_some() || graph.relation(*a, id).is_some())
                });
                let near = anchors.iter().any(|a| {
                    *a != id && graph.object(*a).is_some_and(|ao| ao.bbox().distance_to_box(o.bbox()) <= 0.5)
                });
                if related {
                    score += 0.5;
                    why.push("related to the anchor".to_string());
                } else if near {
                    score += 0.25;
                    why.push("next to the anchor".to_string());
                }
            }
            Scored { id, score, label, why }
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

    #[test]
    fn queries_come_apart() {
        let rooms = vec!["kitchen".to_string(), "living room".to_string(), "bedroom".to_string()];
        let p = parse("Go to the mug on the kitchen table", &rooms);
        assert_eq!(p.object, "mug");
        assert_eq!(p.anchor, Some(("kitchen table".into(), "on the".into())));
        let p = parse("the lamp in the bedroom", &rooms);
        assert_eq!((p.object.as_str(), p.room.as_deref()), ("lamp", Some("bedroom")));
        let p = parse("go near the nearest sink!", &rooms);
        assert!(p.nearest && p.object == "sink", "{p:?}");
        let p = parse("somewhere to sit near the TV", &rooms);
        assert!(p.function_kinds.contains(&"chair"), "{p:?}");
        assert_eq!(p.anchor.as_ref().map(|a| a.0.as_str()), Some("tv"));
        let p = parse("find the red chair in the living room", &rooms);
        assert_eq!((p.object.as_str(), p.room.as_deref()), ("red chair", Some("living room")));
    }
}
