//! The room layer of [`SceneGraph`]: rooms, their objects, extents and adjacency (traversals).

use zing3d_geometry::Aabb;

use crate::error::{GraphError, Result};
use crate::ids::{ObjectId, RoomId};
use crate::room::{Doorway, FloorNode, RoomNode, Stair};

use super::{SceneGraph, next_id};

impl SceneGraph {
    /// Adds a room and returns its new id (ids increase and are never reused).
    ///
    /// # Panics
    /// When every room id has been handed out ([`GraphError::IdsExhausted`]), which only a loaded file
    /// claiming `next_room_id: 4294967295` can lead to; [`SceneGraph::try_insert_room`] returns the error
    /// instead.
    pub fn insert_room(&mut self, room: RoomNode) -> RoomId {
        match self.try_insert_room(room) {
            Ok(id) => id,
            Err(e) => panic!("{e}"),
        }
    }

    /// [`SceneGraph::insert_room`], failing with [`GraphError::IdsExhausted`] (the graph unchanged) when
    /// every room id has been handed out.
    pub fn try_insert_room(&mut self, room: RoomNode) -> Result<RoomId> {
        let id = RoomId(self.next_room);
        self.next_room = next_id(self.next_room, "room")?;
        self.rooms.insert(id, room);
        self.changes.rooms.mark_added(id);
        Ok(id)
    }

    /// The room with this id.
    pub fn room(&self, id: RoomId) -> Option<&RoomNode> {
        self.rooms.get(&id)
    }

    /// The room with this id, for editing (recorded as an update).
    pub fn room_mut(&mut self, id: RoomId) -> Option<&mut RoomNode> {
        let room = self.rooms.get_mut(&id)?;
        self.changes.rooms.mark_updated(id);
        Some(room)
    }

    /// Whether the graph holds this room.
    pub fn contains_room(&self, id: RoomId) -> bool {
        self.rooms.contains_key(&id)
    }

    /// Number of rooms.
    pub fn num_rooms(&self) -> usize {
        self.rooms.len()
    }

    /// Rooms in id order.
    pub fn rooms(&self) -> impl Iterator<Item = (RoomId, &RoomNode)> {
        self.rooms.iter().map(|(&id, r)| (id, r))
    }

    /// The objects in a room, in id order (none for an unknown room).
    pub fn room_objects(&self, id: RoomId) -> impl Iterator<Item = ObjectId> + '_ {
        self.room_members.get(&id).into_iter().flatten().copied()
    }

    /// Removes a room: its objects move to no room and its adjacencies go.
    pub fn remove_room(&mut self, id: RoomId) -> Option<RoomNode> {
        let room = self.rooms.remove(&id)?;
        for obj in self.room_members.remove(&id).unwrap_or_default() {
            if let Some(n) = self.objects.get_mut(&obj) {
                n.room = None;
                self.changes.objects.mark_updated(obj);
            }
        }
        let keys: Vec<(RoomId, RoomId)> =
            self.room_adjacency.keys().filter(|(a, b)| *a == id || *b == id).copied().collect();
        for k in keys {
            self.room_adjacency.remove(&k);
            self.doorways.remove(&k);
            self.changes.room_edges.mark_removed(k);
        }
        self.changes.rooms.mark_removed(id);
        Some(room)
    }

    /// Merges room `gone` into room `keep`, which are one room: `gone`'s objects move to `keep`, the
    /// extents are joined, `gone`'s adjacencies to other rooms are added to `keep`'s (their one between
    /// the two goes) and `gone` is removed. `keep` keeps its type and instance number.
    pub fn merge_rooms(&mut self, keep: RoomId, gone: RoomId) -> Result<()> {
        self.check_room_pair(keep, gone, "cannot be merged into itself")?;
        let members: Vec<ObjectId> = self.room_objects(gone).collect();
        for id in members {
            self.set_object_room(id, Some(keep))?;
        }
        let moved: Vec<(RoomId, u32)> = self
            .room_adjacency
            .iter()
            .filter_map(|(&(a, b), &c)| match (a == gone, b == gone) {
                (true, _) if b != keep => Some((b, c)),
                (_, true) if a != keep => Some((a, c)),
                _ => None,
            })
            .collect();
        for (other, count) in moved {
            self.add_traversals(keep, other, count);
            let door = self.doorways.get(&(gone.min(other), gone.max(other))).copied();
            if let Some(d) = door {
                self.doorways.entry((keep.min(other), keep.max(other))).or_insert(d);
            }
        }
        let extent = self.rooms.get(&gone).and_then(|r| r.extent);
        if let Some(e) = extent
            && let Some(room) = self.room_mut(keep)
        {
            room.extent = Some(room.extent.map_or(e, |k| k.union(&e)));
        }
        self.remove_room(gone);
        Ok(())
    }

    /// Sets a room's extent to the union of its objects' boxes (those with finite coordinates) and
    /// returns it; `None` (extent unchanged) when no member has a finite box.
    pub fn fit_room_extent(&mut self, id: RoomId) -> Result<Option<Aabb>> {
        if !self.rooms.contains_key(&id) {
            return Err(GraphError::UnknownRoom(id));
        }
        let extent = self
            .room_objects(id)
            .filter_map(|o| self.objects.get(&o))
            .map(|n| n.geometry.bbox)
            .filter(|b| b.min.iter().chain(b.max.iter()).all(|v| v.is_finite()))
            .reduce(|a, b| a.union(&b));
        if let Some(e) = extent
            && let Some(room) = self.room_mut(id)
        {
            room.extent = Some(e);
        }
        Ok(extent)
    }

    /// Records that the robot moved directly between two rooms (adds one traversal to their adjacency).
    pub fn add_room_adjacency(&mut self, a: RoomId, b: RoomId) -> Result<()> {
        self.check_room_pair(a, b, "cannot be adjacent to itself")?;
        self.add_traversals(a, b, 1);
        Ok(())
    }

    /// Both rooms exist and are two rooms; `to_itself` ends the error for a room given twice.
    fn check_room_pair(&self, a: RoomId, b: RoomId, to_itself: &str) -> Result<()> {
        for r in [a, b] {
            if !self.rooms.contains_key(&r) {
                return Err(GraphError::UnknownRoom(r));
            }
        }
        if a == b {
            return Err(GraphError::InvalidArgument(format!("{a} {to_itself}")));
        }
        Ok(())
    }

    /// Adds `count` traversals to the adjacency of two known, distinct rooms, recording the change.
    fn add_traversals(&mut self, a: RoomId, b: RoomId, count: u32) {
        let key = (a.min(b), a.max(b));
        let traversals = self.room_adjacency.entry(key).or_insert(0);
        let new = *traversals == 0;
        *traversals = traversals.saturating_add(count);
        if new {
            self.changes.room_edges.mark_added(key);
        } else {
            self.changes.room_edges.mark_updated(key);
        }
    }

    /// Traversals between two rooms (in either order), `None` if never adjacent.
    pub fn room_adjacency(&self, a: RoomId, b: RoomId) -> Option<u32> {
        self.room_adjacency.get(&(a.min(b), a.max(b))).copied()
    }

    /// Room adjacencies as `((smaller id, larger id), traversals)`, in key order.
    pub fn room_adjacencies(&self) -> impl Iterator<Item = ((RoomId, RoomId), u32)> + '_ {
        self.room_adjacency.iter().map(|(&k, &c)| (k, c))
    }

    /// Removes an adjacency (and its doorway), returning its traversal count.
    pub fn remove_room_adjacency(&mut self, a: RoomId, b: RoomId) -> Option<u32> {
        let key = (a.min(b), a.max(b));
        let c = self.room_adjacency.remove(&key)?;
        self.doorways.remove(&key);
        self.changes.room_edges.mark_removed(key);
        Some(c)
    }

    /// Sets the adjacency of two known, distinct rooms exactly: its traversals and its doorway (rooms
    /// adjacent through a doorway the robot never crossed have 0 traversals). The change is recorded
    /// only when something differs.
    pub fn set_room_edge(
        &mut self,
        a: RoomId,
        b: RoomId,
        traversals: u32,
        doorway: Option<Doorway>,
    ) -> Result<()> {
        self.check_room_pair(a, b, "cannot be adjacent to itself")?;
        let key = (a.min(b), a.max(b));
        let before = (self.room_adjacency.get(&key).copied(), self.doorways.get(&key).copied());
        if before == (Some(traversals), doorway) {
            return Ok(());
        }
        self.room_adjacency.insert(key, traversals);
        match doorway {
            Some(d) => self.doorways.insert(key, d),
            None => self.doorways.remove(&key),
        };
        if before.0.is_none() {
            self.changes.room_edges.mark_added(key);
        } else {
            self.changes.room_edges.mark_updated(key);
        }
        Ok(())
    }

    /// The doorway between two rooms (in either order), if their adjacency has one.
    pub fn doorway(&self, a: RoomId, b: RoomId) -> Option<&Doorway> {
        self.doorways.get(&(a.min(b), a.max(b)))
    }

    /// Doorways as `((smaller id, larger id), doorway)`, in key order.
    pub fn doorways(&self) -> impl Iterator<Item = ((RoomId, RoomId), &Doorway)> + '_ {
        self.doorways.iter().map(|(&k, d)| (k, d))
    }

    /// The storeys, lowest first (empty without a floor layer).
    pub fn floors(&self) -> &[FloorNode] {
        &self.building.floors
    }

    /// The stairs between storeys.
    pub fn stairs(&self) -> &[Stair] {
        &self.building.stairs
    }

    /// The storey a room is on, when it has one.
    pub fn room_floor(&self, id: RoomId) -> Option<&FloorNode> {
        let k = self.rooms.get(&id)?.floor?;
        self.building.floors.get(k as usize)
    }

    /// Replaces the floor layer: the storeys (numbered `0, 1, ...` in order, heights finite and
    /// rising) and the stairs (between listed storeys, the lower first, finite ends). Rooms keep their
    /// `floor`; one naming a storey no longer listed loses it. Recorded as a building change when
    /// something differs.
    pub fn set_floor_layer(&mut self, floors: Vec<FloorNode>, stairs: Vec<Stair>) -> Result<()> {
        for (k, f) in floors.iter().enumerate() {
            let finite = f.height_m.is_finite() && f.ceiling_m.is_none_or(f64::is_finite);
            if f.index as usize != k || !finite || (k > 0 && floors[k - 1].height_m >= f.height_m) {
                return Err(GraphError::InvalidArgument(format!(
                    "floor {} (at position {k}): storeys are numbered in order with finite, rising heights",
                    f.index
                )));
            }
        }
        for s in &stairs {
            let finite = s.bottom_in_world.iter().chain(s.top_in_world.iter()).all(|v| v.is_finite());
            if s.lower >= s.upper || s.upper as usize >= floors.len() || !finite {
                return Err(GraphError::InvalidArgument(format!(
                    "stairs {} - {}: need two listed storeys, the lower first, and finite ends",
                    s.lower, s.upper
                )));
            }
        }
        if self.building.floors == floors && self.building.stairs == stairs {
            return Ok(());
        }
        let n = floors.len();
        for (id, r) in &mut self.rooms {
            if r.floor.is_some_and(|k| k as usize >= n) {
                r.floor = None;
                self.changes.rooms.mark_updated(*id);
            }
        }
        self.building.floors = floors;
        self.building.stairs = stairs;
        self.changes.building_updated = true;
        Ok(())
    }
}
