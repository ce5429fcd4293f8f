//! Change tracking: what was added, updated or removed since the last drain.

use std::collections::BTreeSet;

use crate::ids::{ObjectId, RoomId};

/// One kind of item's changes. Net effect since the last drain:
/// - added then updated: added;
/// - added then removed: nothing;
/// - removed then added again (edges only; node ids are never reused): updated.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ChangeSet<K: Ord> {
    /// Items that did not exist at the last drain.
    pub added: BTreeSet<K>,
    /// Items that existed at the last drain, still exist, and changed.
    pub updated: BTreeSet<K>,
    /// Items that existed at the last drain and no longer do.
    pub removed: BTreeSet<K>,
}

impl<K: Ord> Default for ChangeSet<K> {
    fn default() -> Self {
        Self { added: BTreeSet::new(), updated: BTreeSet::new(), removed: BTreeSet::new() }
    }
}

impl<K: Ord + Copy> ChangeSet<K> {
    pub(crate) fn mark_added(&mut self, k: K) {
        if self.removed.remove(&k) {
            self.updated.insert(k);
        } else {
            self.added.insert(k);
        }
    }

    pub(crate) fn mark_updated(&mut self, k: K) {
        if !self.added.contains(&k) {
            self.updated.insert(k);
        }
    }

    pub(crate) fn mark_removed(&mut self, k: K) {
        if !self.added.remove(&k) {
            self.updated.remove(&k);
            self.removed.insert(k);
        }
    }

    /// Whether nothing changed.
    pub fn is_empty(&self) -> bool {
        self.added.is_empty() && self.updated.is_empty() && self.removed.is_empty()
    }
}

/// Everything that changed in a graph since the last [`crate::SceneGraph::drain_changes`].
///
/// An object whose room changed is an updated object (membership edges are derived from it); an edge
/// whose predicates, statuses or distances changed is an updated edge.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct GraphChanges {
    /// Object nodes.
    pub objects: ChangeSet<ObjectId>,
    /// Room nodes.
    pub rooms: ChangeSet<RoomId>,
    /// Object-object relations, keyed by (subject, object).
    pub edges: ChangeSet<(ObjectId, ObjectId)>,
    /// Room-room adjacencies, keyed by (smaller id, larger id).
    pub room_edges: ChangeSet<(RoomId, RoomId)>,
    /// Whether the building node changed.
    pub building_updated: bool,
    /// Objects merged into another (absorbed -> kept), among the removed ones: the same physical object
    /// seen twice. Only objects that existed at the last drain are listed, and chains are followed (an
    /// object merged into one that was merged again points at the last).
    pub merged: std::collections::BTreeMap<ObjectId, ObjectId>,
    /// What changed in the scene itself (objects that went, came back, moved or appeared between
    /// visits), as opposed to the graph's bookkeeping above. Such an object is also an updated one.
    pub scene: SceneChanges,
}

/// Changes of the scene since the last drain, net: an object marked removed and then present again is
/// neither; a move linked and then undone is none.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct SceneChanges {
    /// Objects marked removed (evidence of absence).
    pub removed: BTreeSet<ObjectId>,
    /// Objects marked removed before the last drain and seen in place again since.
    pub present_again: BTreeSet<ObjectId>,
    /// Moves linked: the node at the old place -> the node at the new one.
    pub moved: std::collections::BTreeMap<ObjectId, ObjectId>,
    /// Objects marked as having appeared between visits.
    pub added: BTreeSet<ObjectId>,
    /// Old places whose move, linked before the last drain, was undone since (a nearer like node
    /// took the move, or the new node turned out to be another object): the old node points nowhere.
    pub moves_undone: BTreeSet<ObjectId>,
    /// Objects marked added before the last drain that are no longer (one moved here after all).
    pub added_withdrawn: BTreeSet<ObjectId>,
}

impl SceneChanges {
    /// Whether nothing changed.
    pub fn is_empty(&self) -> bool {
        self.removed.is_empty()
            && self.present_again.is_empty()
            && self.moved.is_empty()
            && self.added.is_empty()
            && self.moves_undone.is_empty()
            && self.added_withdrawn.is_empty()
    }

    // The rules of the net change, shared with whoever composes logged changes (`zing3d serve`).

    /// `id` is marked removed: nothing, when it was present again since the last drain.
    pub fn mark_removed(&mut self, id: ObjectId) {
        if !self.present_again.remove(&id) {
            self.removed.insert(id);
        }
    }

    /// `id` is present again: nothing, when it was marked removed since the last drain.
    pub fn mark_present(&mut self, id: ObjectId) {
        if !self.removed.remove(&id) {
            self.present_again.insert(id);
        }
    }

    /// The object is gone from the graph: nothing of it is left to report.
    pub(crate) fn forget(&mut self, id: ObjectId) {
        self.removed.remove(&id);
        self.present_again.remove(&id);
        self.added.remove(&id);
        self.moved.retain(|a, b| *a != id && *b != id);
        self.moves_undone.remove(&id);
        self.added_withdrawn.remove(&id);
    }

    /// A move away from `from` is linked (again): it is no longer an undone one.
    pub fn mark_moved(&mut self, from: ObjectId, to: ObjectId) {
        self.moves_undone.remove(&from);
        self.moved.insert(from, to);
    }

    /// The move away from `from` is undone: nothing, when it was linked since the last drain.
    pub fn mark_move_undone(&mut self, from: ObjectId) {
        if self.moved.remove(&from).is_none() {
            self.moves_undone.insert(from);
        }
    }

    /// `id` is marked added (`true`) or no longer (`false`).
    pub fn mark_added(&mut self, id: ObjectId, added: bool) {
        if added {
            self.added_withdrawn.remove(&id);
            self.added.insert(id);
        } else if !self.added.remove(&id) {
            self.added_withdrawn.insert(id);
        }
    }
}

impl GraphChanges {
    /// Whether nothing changed.
    pub fn is_empty(&self) -> bool {
        self.objects.is_empty()
            && self.rooms.is_empty()
            && self.edges.is_empty()
            && self.room_edges.is_empty()
            && !self.building_updated
            && self.merged.is_empty()
            && self.scene.is_empty()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn net_effects() {
        let mut c = ChangeSet::<u32>::default();
        c.mark_added(1);
        c.mark_updated(1);
        assert_eq!(c.added, BTreeSet::from([1]));
        assert!(c.updated.is_empty());
        c.mark_removed(1);
        assert!(c.is_empty());
        c.mark_updated(2);
        c.mark_removed(2);
        assert_eq!(c.removed, BTreeSet::from([2]));
        assert!(c.updated.is_empty());
        c.mark_added(2);
        assert_eq!(c.updated, BTreeSet::from([2]));
        assert!(c.removed.is_empty() && c.added.is_empty());
    }
}
