//! Edge checks: what the graph says about a ground-truth relation.

use std::collections::BTreeMap;

use serde::{Deserialize, Serialize};
use zing3d_graph::{CheckStatus, ObjectId, SceneGraph};
use zing3d_scene2d::SceneGraph2d;
use zing3d_vocab::{converse_predicate, normalize_predicate};

use crate::inventory::Inventory;
use crate::report::{InventoryReport, evaluate_inventory};

/// The check status the graph holds for "`subject_gid` `predicate` `object_gid`", or `None` when the
/// graph does not state it.
///
/// The graph objects of each gid are those holding any of its members, primary first (see
/// [`crate::GidMatch::objects`]); pairs are tried in that order and the first one that states the
/// fact wins. A pair states it when the relation stored as subject -> object has the predicate
/// (normalised with [`normalize_predicate`]), or the relation stored the other way round has its
/// converse ([`converse_predicate`]: the predicate itself for symmetric ones such as "next to",
/// "right of" for "left of"). A pair whose two gids fell into one graph object (a wrong merge) states
/// nothing.
pub fn relation_check(
    graph: &SceneGraph,
    inventory: &Inventory,
    subject_gid: &str,
    predicate: &str,
    object_gid: &str,
) -> Option<CheckStatus> {
    check_with_report(graph, &evaluate_inventory(graph, inventory), subject_gid, predicate, object_gid)
}

fn check_with_report(
    graph: &SceneGraph,
    report: &InventoryReport,
    subject_gid: &str,
    predicate: &str,
    object_gid: &str,
) -> Option<CheckStatus> {
    let objects_of =
        |gid: &str| -> Vec<ObjectId> { report.gid(gid).map(|g| g.objects.clone()).unwrap_or_default() };
    let (subjects, objects) = (objects_of(subject_gid), objects_of(object_gid));
    let converse = converse_predicate(predicate);
    for &s in &subjects {
        for &o in &objects {
            if s == o {
                continue;
            }
            if let Some(p) = graph.relation(s, o).and_then(|r| r.predicate(predicate)) {
                return Some(p.status);
            }
            let reverse = converse.as_deref().and_then(|c| graph.relation(o, s).and_then(|r| r.predicate(c)));
            if let Some(p) = reverse {
                return Some(p.status);
            }
        }
    }
    None
}

/// One reviewer relation, lifted to gids, and what the graph says about it.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct EdgeCheck {
    /// Gid of the subject.
    pub subject_gid: String,
    /// The predicate, normalised.
    pub predicate: String,
    /// Gid of the object.
    pub object_gid: String,
    /// Chunks whose reference relations state it, ascending.
    pub chunks: Vec<usize>,
    /// [`relation_check`]'s answer: `None` when the graph does not state it.
    pub status: Option<CheckStatus>,
}

/// Every relation of the reference chunks, lifted to gids with the inventory (one entry per distinct
/// `(subject gid, normalised predicate, object gid)`, in that order), with the graph's check status.
/// Relations whose ends the inventory does not list, or that fall on one gid, are left out.
pub fn reference_edge_checks(
    graph: &SceneGraph,
    inventory: &Inventory,
    chunks: &[(usize, SceneGraph2d)],
) -> Vec<EdgeCheck> {
    let mut facts: BTreeMap<(String, String, String), Vec<usize>> = BTreeMap::new();
    for (i, chunk) in chunks {
        let Ok(c) = u32::try_from(*i) else { continue };
        for r in &chunk.relations {
            let (Some(s), Some(o)) = (inventory.gid_of(c, r.subject), inventory.gid_of(c, r.object)) else {
                continue;
            };
            if s != o {
                let key = (s.to_owned(), normalize_predicate(&r.predicate), o.to_owned());
                let list = facts.entry(key).or_default();
                if !list.contains(i) {
                    list.push(*i);
                }
            }
        }
    }
    let report = evaluate_inventory(graph, inventory);
    facts
        .into_iter()
        .map(|((subject_gid, predicate, object_gid), mut chunks)| {
            chunks.sort_unstable();
            let status = check_with_report(graph, &report, &subject_gid, &predicate, &object_gid);
            EdgeCheck { subject_gid, predicate, object_gid, chunks, status }
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::fixtures::{graph_of, inventory_of};

    fn setup() -> (SceneGraph, Inventory, Vec<ObjectId>) {
        let g = graph_of(&[("chair", &[(0, 1)]), ("cabinet", &[(0, 3)]), ("curtain", &[(0, 2)])]);
        let ids = g.object_ids().collect();
        let inv = inventory_of(&[
            ("G1", "chair", &[(0, 1)]),
            ("G2", "curtain", &[(0, 2)]),
            ("G3", "cabinet", &[(0, 3)]),
        ]);
        (g, inv, ids)
    }

    #[test]
    fn finds_the_stored_direction_with_normalised_predicate() {
        let (mut g, inv, ids) = setup();
        g.add_relation(ids[0], "left of", ids[1], 1).expect("objects exist");
        g.set_predicate_status(ids[0], ids[1], "left of", CheckStatus::Consistent).expect("exists");
        assert_eq!(relation_check(&g, &inv, "G1", "  Left   OF", "G3"), Some(CheckStatus::Consistent));
        // Asymmetric: the reverse direction with the same predicate is not the same fact.
        assert_eq!(relation_check(&g, &inv, "G3", "left of", "G1"), None);
        // But its converse is.
        assert_eq!(relation_check(&g, &inv, "G3", "right of", "G1"), Some(CheckStatus::Consistent));
        assert_eq!(relation_check(&g, &inv, "G1", "above", "G3"), None);
        assert_eq!(relation_check(&g, &inv, "G1", "left of", "G9"), None);
    }

    #[test]
    fn symmetric_predicates_match_either_direction() {
        let (mut g, inv, ids) = setup();
        g.add_relation(ids[1], "next to", ids[0], 2).expect("objects exist");
        g.set_predicate_status(ids[1], ids[0], "next to", CheckStatus::Contradicted).expect("exists");
        assert_eq!(relation_check(&g, &inv, "G1", "next to", "G3"), Some(CheckStatus::Contradicted));
        assert_eq!(relation_check(&g, &inv, "G3", "next to", "G1"), Some(CheckStatus::Contradicted));
    }

    #[test]
    fn duplicates_are_searched_primary_first() {
        // The chair is split; only the secondary copy holds the relation.
        let g0 = graph_of(&[("chair", &[(0, 1), (1, 1)]), ("chair", &[(2, 1)]), ("cabinet", &[(0, 3)])]);
        let mut g = g0;
        let ids: Vec<ObjectId> = g.object_ids().collect();
        g.add_relation(ids[1], "left of", ids[2], 1).expect("objects exist");
        let inv = inventory_of(&[("G1", "chair", &[(0, 1), (1, 1), (2, 1)]), ("G3", "cabinet", &[(0, 3)])]);
        assert_eq!(relation_check(&g, &inv, "G1", "left of", "G3"), Some(CheckStatus::Unchecked));
    }

    #[test]
    fn reference_relations_lift_to_gids_and_dedupe() {
        let (mut g, inv, ids) = setup();
        g.add_relation(ids[0], "left of", ids[1], 1).expect("objects exist");
        let rel = |subject, predicate: &str, object| zing3d_scene2d::Relation2d {
            subject,
            predicate: predicate.into(),
            object,
        };
        let chunk = |relations| SceneGraph2d {
            frames: Vec::new(),
            room_type: String::new(),
            objects: Vec::new(),
            relations,
        };
        let chunks = [
            (0, chunk(vec![rel(1, "left of", 3), rel(2, "Left  of", 1), rel(1, "near", 9)])),
            (1, chunk(vec![])),
            (0, chunk(vec![rel(1, "LEFT OF", 3)])),
        ];
        let checks = reference_edge_checks(&g, &inv, &chunks);
        let summary: Vec<(&str, &str, &str, Option<CheckStatus>)> = checks
            .iter()
            .map(|c| (c.subject_gid.as_str(), c.predicate.as_str(), c.object_gid.as_str(), c.status))
            .collect();
        assert_eq!(
            summary,
            [("G1", "left of", "G3", Some(CheckStatus::Unchecked)), ("G2", "left of", "G1", None)]
        );
        assert_eq!(checks[0].chunks, [0]);
    }
}
