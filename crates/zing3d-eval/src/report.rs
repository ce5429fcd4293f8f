//! Node-level evaluation: graph objects against the inventory (duplicates, wrong merges, precision).

use std::collections::{BTreeMap, BTreeSet};
use std::fmt;

use serde::{Deserialize, Serialize};
use zing3d_graph::{ChunkSource, ObjectId, SceneGraph};

use crate::inventory::Inventory;

/// How one graph object fares against the ground truth.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ObjectVerdict {
    /// Maps to exactly one gid and is that gid's primary object: counts for node precision.
    Correct,
    /// Maps to exactly one gid but another graph object is that gid's primary: an extra copy.
    Duplicate,
    /// Its sources span more than one gid: distinct physical objects merged into one.
    WrongMerge,
    /// Its sources map to no gid (no sources, or only ones the inventory does not list).
    Spurious,
}

impl ObjectVerdict {
    /// The verdict as written in reports: `correct`, `duplicate`, `wrong_merge`, `spurious`.
    pub fn as_str(&self) -> &'static str {
        match self {
            ObjectVerdict::Correct => "correct",
            ObjectVerdict::Duplicate => "duplicate",
            ObjectVerdict::WrongMerge => "wrong_merge",
            ObjectVerdict::Spurious => "spurious",
        }
    }
}

/// One graph object and the ground-truth objects its sources map to.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ObjectMatch {
    /// The graph object.
    pub object: ObjectId,
    /// Its label (the vote winner).
    pub label: String,
    /// The distinct gids its sources map to, in inventory order.
    pub gids: Vec<String>,
    /// For each gid in `gids`, how many of the object's sources are members of it.
    pub members_per_gid: Vec<usize>,
    /// Sources the inventory does not list (reported, otherwise ignored).
    pub unknown_sources: Vec<ChunkSource>,
    /// The verdict.
    pub verdict: ObjectVerdict,
}

/// One ground-truth object and the graph objects holding its members.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct GidMatch {
    /// The ground-truth id.
    pub gid: String,
    /// The reviewer's label.
    pub label: String,
    /// Graph objects holding at least one member, primary first: most members, then objects mapping to
    /// this gid only before wrong merges, then smallest id.
    pub objects: Vec<ObjectId>,
    /// Members that no graph object holds (e.g. dropped for too few points).
    pub unassigned_members: Vec<ChunkSource>,
}

impl GidMatch {
    /// The primary graph object (see [`GidMatch::objects`] for the order).
    pub fn primary(&self) -> Option<ObjectId> {
        self.objects.first().copied()
    }

    /// Extra graph objects for this gid: `objects.len() - 1`, or 0 when missed.
    pub fn duplicates(&self) -> usize {
        self.objects.len().saturating_sub(1)
    }
}

/// The result of [`evaluate_inventory`]. See `docs/eval.md` for the definitions.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct InventoryReport {
    /// Number of graph objects.
    pub num_graph_objects: usize,
    /// Number of ground-truth objects.
    pub num_gt_objects: usize,
    /// Per graph object, in id order.
    pub objects: Vec<ObjectMatch>,
    /// Per ground-truth object, in inventory order.
    pub gids: Vec<GidMatch>,
    /// Extra graph objects over all gids: sum over gids of (graph objects holding a member - 1).
    pub duplicates: usize,
    /// Graph objects whose sources span more than one gid.
    pub wrong_merges: Vec<ObjectId>,
    /// Gids no graph object holds any member of.
    pub missed: Vec<String>,
    /// Graph objects whose sources map to no gid.
    pub spurious: Vec<ObjectId>,
    /// Inventory members in no graph object's sources, in (chunk, id) order.
    pub unassigned_members: Vec<ChunkSource>,
    /// Graph objects with verdict [`ObjectVerdict::Correct`].
    pub num_correct: usize,
    /// `num_correct / num_graph_objects` (0 when the graph has no object).
    pub node_precision: f64,
    /// Gids found (held by at least one graph object) / gids (0 when the inventory is empty).
    pub recall: f64,
}

impl InventoryReport {
    /// No duplicates, no wrong merges, no missed and no spurious objects: a one-to-one match.
    pub fn is_exact(&self) -> bool {
        self.duplicates == 0
            && self.wrong_merges.is_empty()
            && self.missed.is_empty()
            && self.spurious.is_empty()
    }

    /// The verdict for one graph object.
    pub fn verdict(&self, object: ObjectId) -> Option<ObjectVerdict> {
        self.objects.iter().find(|m| m.object == object).map(|m| m.verdict)
    }

    /// The match of one gid.
    pub fn gid(&self, gid: &str) -> Option<&GidMatch> {
        self.gids.iter().find(|g| g.gid == gid)
    }
}

fn ratio(num: usize, den: usize) -> f64 {
    if den == 0 { 0.0 } else { num as f64 / den as f64 }
}

/// Maps every graph object's [`zing3d_graph::ObjectNode::sources`] to ground-truth gids and scores the
/// graph's objects (see `docs/eval.md`).
///
/// A gid's **primary** object is the graph object holding most of its members (ties: an object mapping
/// to this gid only before a wrong merge, then the smallest id).
/// A graph object is **correct** when it maps to exactly one gid and is that gid's primary.
pub fn evaluate_inventory(graph: &SceneGraph, inventory: &Inventory) -> InventoryReport {
    let gt = inventory.objects();
    // Per gid index: graph object -> members it holds.
    let mut holders: Vec<BTreeMap<ObjectId, usize>> = vec![BTreeMap::new(); gt.len()];
    let mut objects = Vec::with_capacity(graph.num_objects());
    for (id, node) in graph.objects() {
        let mut per_entry: BTreeMap<usize, usize> = BTreeMap::new();
        let mut unknown_sources = Vec::new();
        for &source in &node.sources {
            match inventory.entry_of(source) {
                Some(i) => *per_entry.entry(i).or_default() += 1,
                None => unknown_sources.push(source),
            }
        }
        for (&i, &n) in &per_entry {
            holders[i].insert(id, n);
        }
        let verdict = match per_entry.len() {
            0 => ObjectVerdict::Spurious,
            1 => ObjectVerdict::Correct, // Refined to Duplicate below once primaries are known.
            _ => ObjectVerdict::WrongMerge,
        };
        objects.push(ObjectMatch {
            object: id,
            label: node.label().to_owned(),
            gids: per_entry.keys().map(|&i| gt[i].gid.clone()).collect(),
            members_per_gid: per_entry.values().copied().collect(),
            unknown_sources,
            verdict,
        });
    }

    let all_sources: BTreeSet<ChunkSource> =
        graph.objects().flat_map(|(_, n)| n.sources.iter().copied()).collect();
    let num_gids_of: BTreeMap<ObjectId, usize> = objects.iter().map(|m| (m.object, m.gids.len())).collect();
    let mut gids = Vec::with_capacity(gt.len());
    for (entry, held) in gt.iter().zip(&holders) {
        // Primary first: most members, then single-gid objects before wrong merges, then smallest id.
        let mut by_size: Vec<(ObjectId, usize)> = held.iter().map(|(&id, &n)| (id, n)).collect();
        by_size.sort_by_key(|&(id, n)| {
            (std::cmp::Reverse(n), num_gids_of.get(&id).copied().unwrap_or(0) > 1, id)
        });
        let unassigned_members =
            entry.members.iter().filter(|m| !all_sources.contains(*m)).copied().collect();
        gids.push(GidMatch {
            gid: entry.gid.clone(),
            label: entry.label.clone(),
            objects: by_size.into_iter().map(|(id, _)| id).collect(),
            unassigned_members,
        });
    }

    for m in &mut objects {
        if m.verdict == ObjectVerdict::Correct {
            let primary = gids.iter().find(|g| g.gid == m.gids[0]).and_then(GidMatch::primary);
            if primary != Some(m.object) {
                m.verdict = ObjectVerdict::Duplicate;
            }
        }
    }

    let of = |v: ObjectVerdict| -> Vec<ObjectId> {
        objects.iter().filter(|m| m.verdict == v).map(|m| m.object).collect()
    };
    let wrong_merges = of(ObjectVerdict::WrongMerge);
    let spurious = of(ObjectVerdict::Spurious);
    let num_correct = objects.iter().filter(|m| m.verdict == ObjectVerdict::Correct).count();
    let mut unassigned_members: Vec<ChunkSource> =
        gids.iter().flat_map(|g| g.unassigned_members.iter().copied()).collect();
    unassigned_members.sort_unstable();
    let missed: Vec<String> = gids.iter().filter(|g| g.objects.is_empty()).map(|g| g.gid.clone()).collect();
    let found = gids.len() - missed.len();
    InventoryReport {
        num_graph_objects: objects.len(),
        num_gt_objects: gt.len(),
        duplicates: gids.iter().map(GidMatch::duplicates).sum(),
        wrong_merges,
        missed,
        spurious,
        unassigned_members,
        num_correct,
        node_precision: ratio(num_correct, objects.len()),
        recall: ratio(found, gt.len()),
        objects,
        gids,
    }
}

fn join<T>(items: &[T], f: impl Fn(&T) -> String) -> String {
    if items.is_empty() { "-".to_owned() } else { items.iter().map(f).collect::<Vec<_>>().join(", ") }
}

fn source_str(s: &ChunkSource) -> String {
    format!("[{}, {}]", s.chunk, s.chunk_object)
}

impl fmt::Display for InventoryReport {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        writeln!(
            f,
            "graph objects {}  GT objects {}  node precision {:.3} ({}/{})  recall {:.3}  exact {}",
            self.num_graph_objects,
            self.num_gt_objects,
            self.node_precision,
            self.num_correct,
            self.num_graph_objects,
            self.recall,
            if self.is_exact() { "yes" } else { "no" }
        )?;
        writeln!(
            f,
            "duplicates {}  wrong merges {}  missed {}  spurious {}  unassigned members {}",
            self.duplicates,
            self.wrong_merges.len(),
            join(&self.missed, String::clone),
            self.spurious.len(),
            join(&self.unassigned_members, source_str)
        )?;
        writeln!(f)?;
        writeln!(f, "{:<10} {:<28} {:<12} {:<12} unknown sources", "object", "label", "gids", "verdict")?;
        for m in &self.objects {
            let gids =
                join(&m.gids.iter().zip(&m.members_per_gid).collect::<Vec<_>>(), |(g, n)| format!("{g}x{n}"));
            writeln!(
                f,
                "{:<10} {:<28} {:<12} {:<12} {}",
                m.object.0,
                truncate(&m.label, 28),
                gids,
                m.verdict.as_str(),
                join(&m.unknown_sources, source_str)
            )?;
        }
        writeln!(f)?;
        writeln!(f, "{:<6} {:<28} {:<16} unassigned members", "gid", "label", "graph objects")?;
        for g in &self.gids {
            writeln!(
                f,
                "{:<6} {:<28} {:<16} {}",
                g.gid,
                truncate(&g.label, 28),
                join(&g.objects, |id| id.0.to_string()),
                join(&g.unassigned_members, source_str)
            )?;
        }
        Ok(())
    }
}

fn truncate(s: &str, max_chars: usize) -> String {
    if s.chars().count() <= max_chars {
        s.to_owned()
    } else {
        let mut t: String = s.chars().take(max_chars.saturating_sub(1)).collect();
        t.push('~');
        t
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::fixtures::{graph_of, inventory_of};

    /// G1 = chair {[0,1],[1,1]}, G2 = table {[0,2],[1,2]}, G3 = lamp {[1,3]}.
    fn inventory() -> Inventory {
        inventory_of(&[
            ("G1", "chair", &[(0, 1), (1, 1)]),
            ("G2", "table", &[(0, 2), (1, 2)]),
            ("G3", "lamp", &[(1, 3)]),
        ])
    }

    #[test]
    fn exact_match() {
        let g = graph_of(&[("chair", &[(0, 1), (1, 1)]), ("table", &[(0, 2), (1, 2)]), ("lamp", &[(1, 3)])]);
        let r = evaluate_inventory(&g, &inventory());
        assert!(r.is_exact(), "{r}");
        assert_eq!((r.num_graph_objects, r.num_gt_objects, r.num_correct), (3, 3, 3));
        assert_eq!((r.node_precision, r.recall), (1.0, 1.0));
        assert!(r.unassigned_members.is_empty());
        assert_eq!(r.objects[0].gids, ["G1"]);
        assert_eq!(r.objects[0].members_per_gid, [2]);
    }

    #[test]
    fn duplicate_counts_extra_objects_and_keeps_the_largest_as_primary() {
        // The chair is split in two, the table in three; the 2-member table copy is primary.
        let g = graph_of(&[
            ("chair", &[(0, 1)]),
            ("chair", &[(1, 1)]),
            ("table", &[(0, 2)]),
            ("table", &[(1, 2), (1, 9)]),
            ("lamp", &[(1, 3)]),
        ]);
        let inv = inventory_of(&[
            ("G1", "chair", &[(0, 1), (1, 1)]),
            ("G2", "table", &[(0, 2), (1, 2), (1, 9)]),
            ("G3", "lamp", &[(1, 3)]),
        ]);
        let r = evaluate_inventory(&g, &inv);
        assert!(!r.is_exact());
        assert_eq!(r.duplicates, 2);
        let ids: Vec<ObjectId> = r.objects.iter().map(|m| m.object).collect();
        assert_eq!(r.gid("G1").and_then(GidMatch::primary), Some(ids[0]), "tie -> smallest id");
        assert_eq!(r.gid("G2").and_then(GidMatch::primary), Some(ids[3]), "most members");
        let verdicts: Vec<ObjectVerdict> = r.objects.iter().map(|m| m.verdict).collect();
        use ObjectVerdict::*;
        assert_eq!(verdicts, [Correct, Duplicate, Duplicate, Correct, Correct]);
        assert_eq!(r.num_correct, 3);
        assert!((r.node_precision - 0.6).abs() < 1e-12);
        assert_eq!(r.recall, 1.0);
        assert!(r.wrong_merges.is_empty() && r.missed.is_empty() && r.spurious.is_empty());
    }

    #[test]
    fn wrong_merge_spans_two_gids() {
        let g = graph_of(&[("chair", &[(0, 1), (1, 1), (0, 2)]), ("table", &[(1, 2)]), ("lamp", &[(1, 3)])]);
        let r = evaluate_inventory(&g, &inventory());
        let ids: Vec<ObjectId> = r.objects.iter().map(|m| m.object).collect();
        assert_eq!(r.wrong_merges, [ids[0]]);
        assert_eq!(r.objects[0].gids, ["G1", "G2"]);
        assert_eq!(r.objects[0].members_per_gid, [2, 1]);
        // The table is split over the merged object and its own: one duplicate. Both hold one member;
        // the clean object wins the tie and stays correct.
        assert_eq!(r.duplicates, 1);
        assert_eq!(r.gid("G2").and_then(GidMatch::primary), Some(ids[1]));
        assert_eq!(r.verdict(ids[1]), Some(ObjectVerdict::Correct));
        assert_eq!(r.num_correct, 2);
        assert!(!r.is_exact());
    }

    #[test]
    fn spurious_objects_map_to_no_gid() {
        let g = graph_of(&[
            ("chair", &[(0, 1), (1, 1)]),
            ("table", &[(0, 2), (1, 2)]),
            ("lamp", &[(1, 3)]),
            ("ghost", &[(4, 4)]),
            ("no sources", &[]),
        ]);
        let r = evaluate_inventory(&g, &inventory());
        let ids: Vec<ObjectId> = r.objects.iter().map(|m| m.object).collect();
        assert_eq!(r.spurious, [ids[3], ids[4]]);
        assert_eq!(r.objects[3].unknown_sources, [ChunkSource { chunk: 4, chunk_object: 4 }]);
        assert!((r.node_precision - 0.6).abs() < 1e-12);
        assert_eq!(r.recall, 1.0);
        assert!(!r.is_exact());
    }

    #[test]
    fn missed_and_unassigned() {
        // The lamp has no graph object; one chair member was dropped.
        let g = graph_of(&[("chair", &[(0, 1)]), ("table", &[(0, 2), (1, 2)])]);
        let r = evaluate_inventory(&g, &inventory());
        assert_eq!(r.missed, ["G3"]);
        assert_eq!(
            r.unassigned_members,
            [ChunkSource { chunk: 1, chunk_object: 1 }, ChunkSource { chunk: 1, chunk_object: 3 }]
        );
        assert_eq!(r.gid("G1").map(|g| g.unassigned_members.len()), Some(1));
        assert_eq!(r.node_precision, 1.0);
        assert!((r.recall - 2.0 / 3.0).abs() < 1e-12);
        assert!(!r.is_exact());
    }

    #[test]
    fn empty_graph_scores_zero_and_misses_all() {
        let g = graph_of(&[]);
        let r = evaluate_inventory(&g, &inventory());
        assert_eq!((r.node_precision, r.recall), (0.0, 0.0));
        assert_eq!(r.missed.len(), 3);
        assert_eq!(r.unassigned_members.len(), 5);
    }

    #[test]
    fn report_serializes_and_displays() {
        let g = graph_of(&[("chair", &[(0, 1), (1, 1), (0, 2)]), ("ghost", &[(7, 7)])]);
        let r = evaluate_inventory(&g, &inventory());
        let json = serde_json::to_value(&r).expect("serializes");
        assert_eq!(json["objects"][0]["verdict"], "wrong_merge");
        assert_eq!(json["unassigned_members"][0], serde_json::json!([1, 2]));
        let back: InventoryReport = serde_json::from_value(json).expect("deserializes");
        assert_eq!(back, r);
        let text = r.to_string();
        assert!(
            text.contains("wrong_merge") && text.contains("G1x2, G2x1") && text.contains("[7, 7]"),
            "{text}"
        );
        assert!(text.contains("missed G3"), "{text}");
    }
}
