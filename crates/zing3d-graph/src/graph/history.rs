//! The scene's history in the graph: objects marked removed and present again, moves between
//! visits (`moved_to` / `moved_from`, one identity across them), objects that appeared. Each change
//! is recorded in [`crate::SceneChanges`] (and the object counts as updated); merging and removing
//! nodes keep the links pointing at nodes that exist.

use crate::error::{GraphError, Result};
use crate::ids::ObjectId;
use crate::object::{ObjectNode, Sighting};

use super::SceneGraph;

impl SceneGraph {
    /// Marks an object removed (`Some`: the sighting that decided it) or present (`None`).
    ///
    /// Marked removed, its relations are retired (they held of an object no longer there): returns
    /// how many. Present again, a move away from it is undone (it did not move).
    pub fn set_removed(&mut self, id: ObjectId, removed: Option<Sighting>) -> Result<usize> {
        let node = self.objects.get_mut(&id).ok_or(GraphError::UnknownObject(id))?;
        let was = node.removed.is_some();
        let changed = node.removed != removed;
        node.removed = removed;
        if changed {
            self.changes.objects.mark_updated(id);
        }
        match (was, removed.is_some()) {
            (false, true) => {
                self.changes.scene.mark_removed(id);
                Ok(self.retire_relations(id))
            }
            (true, false) => {
                self.changes.scene.mark_present(id);
                self.unlink_move(id);
                Ok(0)
            }
            _ => Ok(0),
        }
    }

    fn retire_relations(&mut self, id: ObjectId) -> usize {
        let keys = self.relation_keys_of(id);
        for (s, o) in &keys {
            self.remove_relation(*s, *o);
        }
        keys.len()
    }

    /// Links a move: `from`, the object's node at its old place, is marked removed (at `at`, unless
    /// it already is) and points at `to`, its node at the new place, which points back and is not an
    /// added object. Returns the relations retired. Refused when the two are one node, either is
    /// unknown or either end is linked already, or `to` is itself marked removed.
    pub fn link_move(&mut self, from: ObjectId, to: ObjectId, at: Sighting) -> Result<usize> {
        if from == to {
            return Err(GraphError::InvalidArgument(format!("{from} cannot move to itself")));
        }
        let (a, b) = (
            self.objects.get(&from).ok_or(GraphError::UnknownObject(from))?,
            self.objects.get(&to).ok_or(GraphError::UnknownObject(to))?,
        );
        if a.moved_to.is_some() || b.moved_from.is_some() {
            return Err(GraphError::InvalidArgument(format!("{from} -> {to}: a move is linked already")));
        }
        if b.removed.is_some() {
            return Err(GraphError::InvalidArgument(format!("{to} is marked removed: nothing moved there")));
        }
        let was_added = b.added.is_some();
        let retired = if a.removed.is_none() { self.set_removed(from, Some(at))? } else { 0 };
        if let Some(n) = self.objects.get_mut(&from) {
            n.moved_to = Some(to);
        }
        if let Some(n) = self.objects.get_mut(&to) {
            n.moved_from = Some(from);
            n.added = None;
        }
        if was_added {
            self.changes.scene.mark_added(to, false);
        }
        self.changes.scene.mark_moved(from, to);
        self.changes.objects.mark_updated(from);
        self.changes.objects.mark_updated(to);
        Ok(retired)
    }

    /// Undoes the move away from `from`, if any; returns where it pointed. `from` keeps its state.
    pub fn unlink_move(&mut self, from: ObjectId) -> Option<ObjectId> {
        let to = self.objects.get_mut(&from)?.moved_to.take()?;
        if let Some(n) = self.objects.get_mut(&to)
            && n.moved_from == Some(from)
        {
            n.moved_from = None;
            self.changes.objects.mark_updated(to);
        }
        // Linked before the last drain, the undoing is a change of its own (`moves_undone`), and the
        // two nodes are updated.
        self.changes.scene.mark_move_undone(from);
        self.changes.objects.mark_updated(from);
        Some(to)
    }

    /// Marks an object as having appeared between visits (`Some`: the sighting that decided it), or
    /// not (`None`). An object that moved here is not an added one: refused for it.
    pub fn set_added(&mut self, id: ObjectId, added: Option<Sighting>) -> Result<()> {
        let node = self.objects.get_mut(&id).ok_or(GraphError::UnknownObject(id))?;
        if added.is_some() && node.moved_from.is_some() {
            return Err(GraphError::InvalidArgument(format!("{id} moved here: it is not an added object")));
        }
        let was = node.added.is_some();
        if node.added != added {
            node.added = added;
            self.changes.objects.mark_updated(id);
        }
        if was != added.is_some() {
            self.changes.scene.mark_added(id, added.is_some());
        }
        Ok(())
    }

    /// The object's identity across visits: the first node of its chain of moves (its own id when it
    /// never moved).
    pub fn identity(&self, id: ObjectId) -> ObjectId {
        let mut at = id;
        // A chain never revisits a node; the bound only guards against a corrupt file.
        for _ in 0..=self.objects.len() {
            match self.objects.get(&at).and_then(|n| n.moved_from) {
                Some(prev) if prev != id => at = prev,
                _ => break,
            }
        }
        at
    }

    /// The moves linked: (node at the old place, node at the new one), by old id.
    pub fn moves(&self) -> impl Iterator<Item = (ObjectId, ObjectId)> + '_ {
        self.objects.iter().filter_map(|(&id, n)| n.moved_to.map(|to| (id, to)))
    }

    /// Before `absorb` is merged into `keep`: links to `absorb` point at `keep`, which takes
    /// `absorb`'s links when it has none; a move between the two is undone (one object, one place).
    pub(super) fn repoint_history(&mut self, keep: ObjectId, absorb: ObjectId) {
        let Some(gone) = self.objects.get(&absorb) else { return };
        let (gone_from, gone_to) = (gone.moved_from, gone.moved_to);
        let (keep_from, keep_to) =
            self.objects.get(&keep).map_or((None, None), |n| (n.moved_from, n.moved_to));
        if let Some(n) = self.objects.get_mut(&absorb) {
            (n.moved_from, n.moved_to) = (None, None);
        }
        // A move into `absorb` linked since the last drain was never reported: undone, it is nothing.
        let unreported = gone_from.is_some_and(|f| self.changes.scene.moved.get(&f) == Some(&absorb));
        self.changes.scene.moved.retain(|a, b| *a != absorb && *b != absorb);
        // A node that moved to `absorb`: now to `keep`, unless `keep` came from elsewhere already (or
        // is that node: one object, one place); then its move is undone. Either way both ends agree.
        if let Some(from) = gone_from {
            let relink = keep_from.is_none() && from != keep;
            if let Some(n) = self.objects.get_mut(&from) {
                n.moved_to = relink.then_some(keep);
            }
            // (`from` == `keep`: its move to itself was cleared just above.)
            if relink {
                if let Some(n) = self.objects.get_mut(&keep) {
                    n.moved_from = Some(from);
                }
                self.changes.scene.mark_moved(from, keep);
            } else if from != keep && !unreported {
                self.changes.scene.mark_move_undone(from);
            }
            self.changes.objects.mark_updated(from);
        }
        // A node `absorb` moved to: now `keep`'s, unless `keep` went elsewhere already (or is it).
        if let Some(to) = gone_to {
            let relink = keep_to.is_none() && to != keep;
            if let Some(n) = self.objects.get_mut(&to) {
                n.moved_from = relink.then_some(keep);
            }
            if relink {
                if let Some(n) = self.objects.get_mut(&keep) {
                    n.moved_to = Some(to);
                }
                self.changes.scene.mark_moved(keep, to);
            }
            self.changes.objects.mark_updated(to);
        }
    }

    /// `node`, just removed from the graph: its partners forget it.
    pub(super) fn forget_history(&mut self, id: ObjectId, node: &ObjectNode) {
        if let Some(to) = node.moved_to
            && let Some(n) = self.objects.get_mut(&to)
            && n.moved_from == Some(id)
        {
            n.moved_from = None;
            self.changes.objects.mark_updated(to);
        }
        if let Some(from) = node.moved_from
            && let Some(n) = self.objects.get_mut(&from)
            && n.moved_to == Some(id)
        {
            n.moved_to = None;
            self.changes.objects.mark_updated(from);
        }
        self.changes.scene.forget(id);
    }
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]

    use crate::fixtures::tiny_graph as living_room;
    use crate::object::Sighting;

    fn at(frame: u32) -> Sighting {
        Sighting { visit: 2, frame_index: frame, timestamp_s: None }
    }

    #[test]
    fn a_removed_object_retires_its_relations_and_present_again_undoes_its_move() {
        let (mut g, t) = living_room();
        g.drain_changes();
        let before = g.relation_keys_of(t.cup).len();
        assert!(before > 0);
        assert_eq!(g.set_removed(t.cup, Some(at(3))).unwrap(), before);
        assert!(g.relation_keys_of(t.cup).is_empty());
        let ch = g.drain_changes();
        assert!(ch.scene.removed.contains(&t.cup) && ch.objects.updated.contains(&t.cup));
        // Removed and present again within one drain is nothing for the scene.
        g.set_removed(t.lamp, Some(at(4))).unwrap();
        g.set_removed(t.lamp, None).unwrap();
        assert!(g.pending_changes().scene.is_empty());
        g.drain_changes();
        // The cup went to where the lamp is... a move links both ways, one identity.
        g.set_removed(t.cup, None).unwrap();
        g.link_move(t.cup, t.lamp, at(5)).unwrap();
        assert_eq!(g.object(t.cup).unwrap().moved_to, Some(t.lamp));
        assert_eq!(g.object(t.lamp).unwrap().moved_from, Some(t.cup));
        assert!(g.object(t.cup).unwrap().removed.is_some(), "the old place is marked removed");
        assert_eq!(g.identity(t.lamp), t.cup);
        assert_eq!(g.moves().collect::<Vec<_>>(), vec![(t.cup, t.lamp)]);
        assert!(g.link_move(t.table, t.lamp, at(5)).is_err(), "one move into a node");
        assert!(g.set_added(t.lamp, Some(at(5))).is_err(), "a moved object is not an added one");
        // Seen in place again: it did not move.
        g.set_removed(t.cup, None).unwrap();
        assert_eq!((g.object(t.cup).unwrap().moved_to, g.object(t.lamp).unwrap().moved_from), (None, None));
        assert_eq!(g.identity(t.lamp), t.lamp);
    }

    #[test]
    fn merging_and_removing_nodes_keep_the_links_on_nodes_that_exist() {
        let (mut g, t) = living_room();
        g.link_move(t.cup, t.lamp, at(1)).unwrap();
        // The new place's node is merged into another: the link follows it.
        g.merge_objects(t.table, t.lamp).unwrap();
        assert_eq!(g.object(t.cup).unwrap().moved_to, Some(t.table));
        assert_eq!(g.object(t.table).unwrap().moved_from, Some(t.cup));
        assert_eq!(g.pending_changes().scene.moved.get(&t.cup), Some(&t.table));
        // The old and the new node merged: one object, one place, no move.
        g.merge_objects(t.table, t.cup).unwrap();
        assert_eq!(g.object(t.table).unwrap().moved_from, None);
        assert!(g.moves().next().is_none() && g.pending_changes().scene.moved.is_empty());
        // A removed node's partner forgets it.
        let (mut g, t) = living_room();
        g.link_move(t.cup, t.lamp, at(1)).unwrap();
        g.remove_object(t.lamp);
        assert_eq!(g.object(t.cup).unwrap().moved_to, None);
        assert!(g.pending_changes().scene.moved.is_empty());
    }

    #[test]
    fn merging_two_moves_targets_keeps_one_move_linked_both_ways() {
        // Cup -> lamp and table -> sofa; then the lamp and the sofa are found to be one node.
        let (mut g, t) = living_room();
        g.link_move(t.cup, t.lamp, at(1)).unwrap();
        g.link_move(t.table, t.sofa, at(1)).unwrap();
        g.merge_objects(t.lamp, t.sofa).unwrap();
        let moves: Vec<_> = g.moves().collect();
        assert_eq!(moves, vec![(t.cup, t.lamp)], "the kept node's own move stays");
        assert_eq!(g.object(t.lamp).unwrap().moved_from, Some(t.cup));
        assert_eq!(g.object(t.table).unwrap().moved_to, None, "the other move is undone, both ends");
        assert_eq!(g.pending_changes().scene.moved.len(), 1);
        // Linked and undone within one drain: no undoing to report.
        assert!(g.pending_changes().scene.moves_undone.is_empty());
        // Every link names its partner back.
        for (from, to) in g.moves() {
            assert_eq!(g.object(to).unwrap().moved_from, Some(from));
        }
    }

    #[test]
    fn a_reported_move_undone_by_a_merge_is_reported_undone() {
        // Cup -> lamp and table -> sofa, reported; then the lamp and the sofa are one node: the
        // table's move is undone, and the next drain says so.
        let (mut g, t) = living_room();
        g.link_move(t.cup, t.lamp, at(1)).unwrap();
        g.link_move(t.table, t.sofa, at(1)).unwrap();
        g.drain_changes();
        g.merge_objects(t.lamp, t.sofa).unwrap();
        let scene = g.drain_changes().scene;
        assert!(scene.moves_undone.contains(&t.table) && !scene.moves_undone.contains(&t.cup), "{scene:?}");
    }

    #[test]
    fn undoing_a_move_or_an_addition_reported_before_is_a_change_of_its_own() {
        let (mut g, t) = living_room();
        g.link_move(t.cup, t.lamp, at(1)).unwrap();
        g.set_added(t.sofa, Some(at(1))).unwrap();
        let first = g.drain_changes().scene;
        assert_eq!((first.moved.len(), first.added.len()), (1, 1));
        assert!(first.moves_undone.is_empty() && first.added_withdrawn.is_empty());
        // Undone after the drain: the next drain says so.
        assert_eq!(g.unlink_move(t.cup), Some(t.lamp));
        g.set_added(t.sofa, None).unwrap();
        let second = g.drain_changes().scene;
        assert!(second.moved.is_empty() && second.added.is_empty());
        assert!(second.moves_undone.contains(&t.cup) && second.added_withdrawn.contains(&t.sofa));
        // Linked and undone within one drain: nothing at all.
        g.link_move(t.cup, t.table, at(2)).unwrap();
        g.unlink_move(t.cup);
        assert!(g.pending_changes().scene.is_empty(), "{:?}", g.pending_changes().scene);
        // Undone, then linked again before the drain: a move, not an undone one.
        g.link_move(t.cup, t.table, at(2)).unwrap();
        g.drain_changes();
        g.unlink_move(t.cup);
        g.link_move(t.cup, t.lamp, at(3)).unwrap();
        let third = g.drain_changes().scene;
        assert_eq!(third.moved.get(&t.cup), Some(&t.lamp));
        assert!(third.moves_undone.is_empty());
        // An added node a move later ends at is withdrawn as added.
        g.set_added(t.sofa, Some(at(3))).unwrap();
        g.drain_changes();
        g.unlink_move(t.cup);
        g.link_move(t.cup, t.sofa, at(4)).unwrap();
        let fourth = g.drain_changes().scene;
        assert!(fourth.added_withdrawn.contains(&t.sofa) && fourth.moved.get(&t.cup) == Some(&t.sofa));
    }

    #[test]
    fn a_removed_node_merged_with_its_new_place_is_present_with_no_move() {
        let (mut g, t) = living_room();
        g.link_move(t.cup, t.lamp, at(1)).unwrap();
        assert!(g.object(t.cup).unwrap().removed.is_some());
        g.merge_objects(t.cup, t.lamp).unwrap();
        let cup = g.object(t.cup).unwrap();
        assert_eq!((cup.removed, cup.moved_to, cup.moved_from), (None, None, None));
        assert!(g.moves().next().is_none());
    }
}
