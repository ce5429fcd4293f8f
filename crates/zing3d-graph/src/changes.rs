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
