//! The scene graph: layers, edges, spatial index and change tracking.

use std::collections::{BTreeMap, BTreeSet};

use zing3d_geometry::{Aabb, PointCloud, voxel_downsample_capped};

use crate::changes::GraphChanges;
use crate::config::GraphConfig;
use crate::error::{GraphError, Result};
use crate::ids::{ObjectId, RoomId};
use crate::object::{ObjectGeometry, ObjectNode};
use crate::relation::Relation;
use crate::room::{BuildingNode, Doorway, RoomNode};
use crate::spatial::SpatialIndex;

mod history;
mod relations;
mod rooms;

/// A 3D scene graph: a building, its rooms, their objects, and the edges between them.
///
/// See the crate docs for the concepts and invariants.
#[derive(Debug, Clone)]
pub struct SceneGraph {
    config: GraphConfig,
    building: BuildingNode,
    objects: BTreeMap<ObjectId, ObjectNode>,
    rooms: BTreeMap<RoomId, RoomNode>,
    relations: BTreeMap<(ObjectId, ObjectId), Relation>,
    /// For each object, the other end of each of its relations (either direction).
    neighbors: BTreeMap<ObjectId, BTreeSet<ObjectId>>,
    room_members: BTreeMap<RoomId, BTreeSet<ObjectId>>,
    room_adjacency: BTreeMap<(RoomId, RoomId), u32>,
    /// The doorway of a room adjacency, keyed as the adjacency is.
    doorways: BTreeMap<(RoomId, RoomId), Doorway>,
    next_object: u32,
    next_room: u32,
    index: SpatialIndex,
    changes: GraphChanges,
}

impl Default for SceneGraph {
    fn default() -> Self {
        Self::with_valid_config(GraphConfig::default())
    }
}

impl SceneGraph {
    /// An empty graph; fails if the config does not validate.
    pub fn new(config: GraphConfig) -> Result<Self> {
        config.validate()?;
        Ok(Self::with_valid_config(config))
    }

    fn with_valid_config(config: GraphConfig) -> Self {
        let index = SpatialIndex::new(config.spatial_cell_m);
        Self {
            config,
            building: BuildingNode::default(),
            objects: BTreeMap::new(),
            rooms: BTreeMap::new(),
            relations: BTreeMap::new(),
            neighbors: BTreeMap::new(),
            room_members: BTreeMap::new(),
            room_adjacency: BTreeMap::new(),
            doorways: BTreeMap::new(),
            next_object: 0,
            next_room: 0,
            index,
            changes: GraphChanges::default(),
        }
    }

    /// The graph's configuration.
    pub fn config(&self) -> &GraphConfig {
        &self.config
    }

    // ----- building -----

    /// The building (root) node.
    pub fn building(&self) -> &BuildingNode {
        &self.building
    }

    /// The building node, for editing (recorded as a change).
    pub fn building_mut(&mut self) -> &mut BuildingNode {
        self.changes.building_updated = true;
        &mut self.building
    }

    // ----- objects -----

    /// Adds an object and returns its new id (ids increase and are never reused).
    ///
    /// The cloud is voxel-downsampled at `voxel_size_m` and capped at `max_points_per_object`;
    /// descriptions and observations are bounded; confidence is clamped to `[0, 1]`. The geometry is
    /// stored as given (build it with [`ObjectGeometry::from_cloud`] to match the cloud). The object
    /// starts in no room: see [`SceneGraph::set_object_room`].
    ///
    /// # Panics
    /// When every object id has been handed out ([`GraphError::IdsExhausted`]), which only a loaded file
    /// claiming `next_object_id: 4294967295` can lead to; [`SceneGraph::try_insert_object`] returns the
    /// error instead.
    pub fn insert_object(&mut self, node: ObjectNode) -> ObjectId {
        match self.try_insert_object(node) {
            Ok(id) => id,
            Err(e) => panic!("{e}"),
        }
    }

    /// [`SceneGraph::insert_object`], failing with [`GraphError::IdsExhausted`] (the graph unchanged)
    /// when every object id has been handed out.
    pub fn try_insert_object(&mut self, mut node: ObjectNode) -> Result<ObjectId> {
        let id = ObjectId(self.next_object);
        self.next_object = next_id(self.next_object, "object")?;
        node.room = None;
        node.cloud =
            voxel_downsample_capped(&node.cloud, self.config.voxel_size_m, self.config.max_points_per_object);
        node.normalize(self.config.max_descriptions, self.config.max_observations);
        self.index.insert(id, node.geometry.bbox);
        self.objects.insert(id, node);
        self.changes.objects.mark_added(id);
        Ok(id)
    }

    /// The object with this id.
    pub fn object(&self, id: ObjectId) -> Option<&ObjectNode> {
        self.objects.get(&id)
    }

    /// The object with this id, for editing its plain-data fields (recorded as an update).
    pub fn object_mut(&mut self, id: ObjectId) -> Option<&mut ObjectNode> {
        let node = self.objects.get_mut(&id)?;
        self.changes.objects.mark_updated(id);
        Some(node)
    }

    /// Whether the graph holds this object.
    pub fn contains_object(&self, id: ObjectId) -> bool {
        self.objects.contains_key(&id)
    }

    /// Number of objects.
    pub fn num_objects(&self) -> usize {
        self.objects.len()
    }

    /// Objects in id order.
    pub fn objects(&self) -> impl Iterator<Item = (ObjectId, &ObjectNode)> {
        self.objects.iter().map(|(&id, n)| (id, n))
    }

    /// Object ids in order.
    pub fn object_ids(&self) -> impl Iterator<Item = ObjectId> + '_ {
        self.objects.keys().copied()
    }

    /// Removes an object with its relations and room membership.
    pub fn remove_object(&mut self, id: ObjectId) -> Option<ObjectNode> {
        let node = self.objects.remove(&id)?;
        for other in self.neighbors.remove(&id).unwrap_or_default() {
            for key in [(id, other), (other, id)] {
                if self.relations.remove(&key).is_some() {
                    self.changes.edges.mark_removed(key);
                }
            }
            if let Some(set) = self.neighbors.get_mut(&other) {
                set.remove(&id);
            }
        }
        if let Some(room) = node.room
            && let Some(members) = self.room_members.get_mut(&room)
        {
            members.remove(&id);
        }
        self.index.remove(id);
        self.changes.objects.mark_removed(id);
        self.forget_history(id, &node);
        Some(node)
    }

    /// Replaces an object's cloud and recomputes its geometry from it (robust centroid, tight box, gravity
    /// box with the graph's up); the spatial index follows. Distances of the object's relations become
    /// unknown (NaN) until [`SceneGraph::refresh_relation_distances`].
    ///
    /// Fails, changing nothing, if the object is unknown or the cloud has no finite point.
    pub fn update_object_geometry(&mut self, id: ObjectId, cloud: &PointCloud) -> Result<()> {
        if !self.objects.contains_key(&id) {
            return Err(GraphError::UnknownObject(id));
        }
        let cloud =
            voxel_downsample_capped(cloud, self.config.voxel_size_m, self.config.max_points_per_object);
        let geometry = ObjectGeometry::from_cloud(&cloud, self.config.world_up)
            .ok_or_else(|| GraphError::InvalidArgument(format!("new cloud of {id} has no finite point")))?;
        if let Some(node) = self.objects.get_mut(&id) {
            node.cloud = cloud;
        }
        self.set_object_geometry(id, geometry)
    }

    /// Sets an object's centroid and boxes (its cloud is left as it is); the spatial index follows.
    /// Distances of the object's relations become unknown (NaN).
    pub fn set_object_geometry(&mut self, id: ObjectId, geometry: ObjectGeometry) -> Result<()> {
        let node = self.objects.get_mut(&id).ok_or(GraphError::UnknownObject(id))?;
        node.geometry = geometry;
        self.index.insert(id, geometry.bbox);
        self.changes.objects.mark_updated(id);
        self.invalidate_relation_distances(id);
        Ok(())
    }

    fn invalidate_relation_distances(&mut self, id: ObjectId) {
        for key in self.relation_keys_of(id) {
            if let Some(r) = self.relations.get_mut(&key) {
                r.invalidate_distances();
                self.changes.edges.mark_updated(key);
            }
        }
    }

    /// Puts an object in a room, or in none.
    pub fn set_object_room(&mut self, id: ObjectId, room: Option<RoomId>) -> Result<()> {
        if let Some(r) = room
            && !self.rooms.contains_key(&r)
        {
            return Err(GraphError::UnknownRoom(r));
        }
        let node = self.objects.get_mut(&id).ok_or(GraphError::UnknownObject(id))?;
        let old = std::mem::replace(&mut node.room, room);
        if old == room {
            return Ok(());
        }
        if let Some(o) = old
            && let Some(m) = self.room_members.get_mut(&o)
        {
            m.remove(&id);
        }
        if let Some(r) = room {
            self.room_members.entry(r).or_default().insert(id);
        }
        self.changes.objects.mark_updated(id);
        Ok(())
    }

    /// Objects whose axis-aligned boxes overlap or touch `query` grown by `margin_m` on every side,
    /// sorted by id. Answered from the spatial index (cost grows with the objects nearby, not the graph).
    /// Objects whose box has a NaN coordinate are never returned.
    pub fn objects_near(&self, query: &Aabb, margin_m: f64) -> Vec<ObjectId> {
        self.index.query(query, margin_m)
    }

    // ----- merging -----

    /// Merges object `absorb` into `keep`, then removes `absorb`.
    ///
    /// - the node follows the object's merge policy (`object.rs`): label votes add up (the winner is
    ///   recomputed); descriptions, observations and sources are unioned and bounded as on insert;
    ///   confidence is the larger; category is `keep`'s unless empty; the clouds are unioned,
    ///   re-voxelized and capped, and the geometry is recomputed from the union when both objects had
    ///   points, else the boxes are unioned ([`ObjectGeometry::union`]);
    /// - the room is `keep`'s unless it has none;
    /// - `absorb`'s relations are re-pointed to `keep`: predicate supports add up (a predicate whose
    ///   statuses disagree becomes unchecked), relations between the two are dropped; distances of all
    ///   `keep`'s relations become unknown (NaN) until [`SceneGraph::refresh_relation_distances`].
    pub fn merge_objects(&mut self, keep: ObjectId, absorb: ObjectId) -> Result<()> {
        if keep == absorb {
            return Err(GraphError::InvalidArgument(format!("cannot merge {keep} into itself")));
        }
        if !self.objects.contains_key(&keep) {
            return Err(GraphError::UnknownObject(keep));
        }
        let Some(gone) = self.objects.get(&absorb).cloned() else {
            return Err(GraphError::UnknownObject(absorb));
        };
        // Relations first, while both ends exist.
        for other in self.neighbors.remove(&absorb).unwrap_or_default() {
            if let Some(set) = self.neighbors.get_mut(&other) {
                set.remove(&absorb);
                if set.is_empty() {
                    self.neighbors.remove(&other);
                }
            }
            for (old, new) in [((absorb, other), (keep, other)), ((other, absorb), (other, keep))] {
                let Some(rel) = self.relations.remove(&old) else { continue };
                self.changes.edges.mark_removed(old);
                if other == keep {
                    continue; // a relation between the two merged objects would be a self-loop
                }
                match self.relations.get_mut(&new) {
                    Some(mine) => {
                        mine.absorb(rel);
                        self.changes.edges.mark_updated(new);
                    }
                    None => {
                        let mut rel = rel;
                        rel.invalidate_distances();
                        self.insert_relation_unchecked(new, rel);
                    }
                }
            }
        }
        self.repoint_history(keep, absorb);
        let node = self.objects.get_mut(&keep).ok_or(GraphError::UnknownObject(keep))?;
        let was_added = node.added.is_some();
        node.absorb(&gone, &self.config);
        let (now_added, back) = (node.added.is_some(), node.removed.is_some() && gone.removed.is_none());
        if was_added != now_added {
            self.changes.scene.mark_added(keep, now_added);
        }
        let (bbox, keep_room) = (node.geometry.bbox, node.room);
        self.index.insert(keep, bbox);
        self.changes.objects.mark_updated(keep);
        self.invalidate_relation_distances(keep);
        let existed_at_drain = !self.changes.objects.added.contains(&absorb);
        self.remove_object(absorb);
        for target in self.changes.merged.values_mut() {
            if *target == absorb {
                *target = keep;
            }
        }
        if existed_at_drain {
            self.changes.merged.insert(absorb, keep);
        }
        if keep_room.is_none() && gone.room.is_some() {
            self.set_object_room(keep, gone.room)?;
        }
        if back {
            // A removed node merged with one seen in place: the object is there.
            self.set_removed(keep, None)?;
        }
        Ok(())
    }

    // ----- change tracking -----

    /// What changed since the last drain (or since the graph was created or loaded).
    pub fn pending_changes(&self) -> &GraphChanges {
        &self.changes
    }

    /// Returns what changed since the last drain and starts recording afresh.
    pub fn drain_changes(&mut self) -> GraphChanges {
        std::mem::take(&mut self.changes)
    }

    // ----- for the file format -----

    pub(crate) fn next_ids(&self) -> (u32, u32) {
        (self.next_object, self.next_room)
    }

    /// Rebuilds a graph from loaded parts; the caller has checked every id reference, and that the next
    /// ids are above every id.
    pub(crate) fn from_parts(parts: GraphParts) -> Self {
        let mut g = Self::with_valid_config(parts.config);
        g.building = parts.building;
        g.next_object = parts.next_object;
        g.next_room = parts.next_room;
        g.rooms = parts.rooms;
        for (id, node) in parts.objects {
            if let Some(r) = node.room {
                g.room_members.entry(r).or_default().insert(id);
            }
            g.index.insert(id, node.geometry.bbox);
            g.objects.insert(id, node);
        }
        for (key, r) in parts.relations {
            g.insert_relation_unchecked(key, r);
        }
        g.room_adjacency = parts.room_adjacency;
        g.doorways = parts.doorways;
        g.changes = GraphChanges::default();
        g
    }
}

/// The id counter after handing out `current`: `current + 1`, or [`GraphError::IdsExhausted`] when that
/// does not fit (so `u32::MAX` itself is never handed out: the counter must stay above every id).
fn next_id(current: u32, layer: &'static str) -> Result<u32> {
    current.checked_add(1).ok_or(GraphError::IdsExhausted { layer })
}

/// Everything a file holds, checked for consistency by the reader.
#[derive(Debug)]
pub(crate) struct GraphParts {
    pub config: GraphConfig,
    pub building: BuildingNode,
    pub next_object: u32,
    pub next_room: u32,
    pub rooms: BTreeMap<RoomId, RoomNode>,
    pub objects: BTreeMap<ObjectId, ObjectNode>,
    pub relations: BTreeMap<(ObjectId, ObjectId), Relation>,
    pub room_adjacency: BTreeMap<(RoomId, RoomId), u32>,
    pub doorways: BTreeMap<(RoomId, RoomId), Doorway>,
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::fixtures::{grid_cloud, observation, tiny_graph};
    use crate::relation::CheckStatus;
    use crate::spatial::boxes_overlap;
    use nalgebra::Point3;
    use proptest::prelude::*;

    fn cube_box(c: [f64; 3], half: f64) -> Aabb {
        Aabb::new(
            Point3::new(c[0] - half, c[1] - half, c[2] - half),
            Point3::new(c[0] + half, c[1] + half, c[2] + half),
        )
    }

    #[test]
    fn ids_are_monotonic_and_never_reused() {
        let mut g = SceneGraph::default();
        let a = g.insert_object(ObjectNode::new("a", ObjectGeometry::from_aabb(cube_box([0.0; 3], 0.1))));
        let b = g.insert_object(ObjectNode::new("b", ObjectGeometry::from_aabb(cube_box([0.0; 3], 0.1))));
        assert_eq!((a, b), (ObjectId(0), ObjectId(1)));
        assert!(g.remove_object(b).is_some());
        assert!(g.remove_object(b).is_none());
        let c = g.insert_object(ObjectNode::new("c", ObjectGeometry::from_aabb(cube_box([0.0; 3], 0.1))));
        assert_eq!(c, ObjectId(2));
        assert!(g.contains_object(a) && !g.contains_object(b));
        assert_eq!(g.num_objects(), 2);
        assert_eq!(g.object_ids().collect::<Vec<_>>(), [a, c]);
        assert_eq!(g.object(c).map(|n| n.label()), Some("c"));
        let r0 = g.insert_room(RoomNode::new("x"));
        g.remove_room(r0);
        assert_eq!(g.insert_room(RoomNode::new("y")), RoomId(1));
        assert!(SceneGraph::new(GraphConfig { spatial_cell_m: 0.0, ..Default::default() }).is_err());
    }

    #[test]
    fn insert_bounds_cloud_and_lists() {
        let config = GraphConfig { max_points_per_object: 50, max_descriptions: 1, ..Default::default() };
        let mut g = SceneGraph::new(config).expect("valid");
        let cloud = grid_cloud([0.0; 3], 6, [1, 2, 3]); // 216 points
        let node = ObjectNode::from_cloud("box", cloud, g.config().world_up)
            .expect("finite")
            .with_description("one")
            .with_description("two")
            .with_confidence(-3.0);
        let id = g.insert_object(node);
        let n = g.object(id).expect("inserted");
        assert!(n.cloud().len() <= 50 && n.cloud().len() > 10, "{}", n.cloud().len());
        assert!(n.cloud().has_colors());
        assert_eq!(n.descriptions, ["one"]);
        assert_eq!(n.confidence, 0.0);
        // A 2 cm voxel does not move 5 cm-spaced points much.
        let mut g = SceneGraph::default();
        let id = g.insert_object(
            ObjectNode::from_cloud("box", grid_cloud([0.0; 3], 3, [1, 2, 3]), WorldUp::z_up())
                .expect("finite"),
        );
        assert_eq!(g.object(id).map(|n| n.cloud().len()), Some(27));
    }

    use zing3d_geometry::WorldUp;

    #[test]
    fn relations_validate_and_normalise() {
        let (mut g, t) = tiny_graph();
        assert!(matches!(g.add_relation(t.cup, "on", t.cup, 1), Err(GraphError::InvalidArgument(_))));
        assert!(matches!(g.add_relation(t.cup, "  ", t.table, 1), Err(GraphError::InvalidArgument(_))));
        assert!(matches!(g.add_relation(t.cup, "on", ObjectId(99), 1), Err(GraphError::UnknownObject(_))));
        g.add_relation(t.cup, " ON ", t.table, 2).expect("valid");
        let r = g.relation(t.cup, t.table).expect("exists");
        assert_eq!(r.predicate("on").map(|p| (p.support, p.status)), Some((5, CheckStatus::Consistent)));
        assert_eq!(r.num_predicates(), 2);
        let (d, closest) = (r.distance_m, r.closest_distance_m);
        assert!(g.relation(t.table, t.cup).is_none(), "relations are directed");
        assert!(matches!(
            g.set_predicate_status(t.cup, t.table, "under", CheckStatus::Consistent),
            Err(GraphError::UnknownPredicate { .. })
        ));
        assert!(matches!(
            g.set_relation_distances(t.table, t.cup, 1.0, 0.5),
            Err(GraphError::UnknownRelation(..))
        ));
        // Distances were refreshed by the fixture: the cup sits on the table's top face.
        assert!(d.is_finite() && d > 0.1, "{d}");
        assert!((closest - 0.06).abs() < 1e-5, "{closest}"); // 0.27 (cup bottom) - 0.21 (table top)
        assert_eq!(g.relation_keys_of(t.table), [(t.sofa, t.table), (t.cup, t.table)]);
        assert!(g.remove_relation(t.sofa, t.table).is_some());
        assert_eq!(g.relation_keys_of(t.table), [(t.cup, t.table)]);
        assert_eq!(g.num_relations(), 2);
    }

    #[test]
    fn removing_an_object_removes_its_edges_and_membership() {
        let (mut g, t) = tiny_graph();
        g.drain_changes();
        let cup = g.remove_object(t.cup).expect("exists");
        assert_eq!(cup.label(), "cup");
        assert_eq!(g.num_relations(), 1);
        assert!(g.relation(t.sofa, t.table).is_some());
        assert_eq!(g.room_objects(t.living).collect::<Vec<_>>(), [t.sofa, t.table]);
        assert!(g.objects_near(cup.bbox(), 0.0).iter().all(|&id| id != t.cup));
        let ch = g.drain_changes();
        assert_eq!(ch.objects.removed, BTreeSet::from([t.cup]));
        assert_eq!(ch.edges.removed, BTreeSet::from([(t.cup, t.table), (t.lamp, t.cup)]));
        assert!(g.relation_keys_of(t.lamp).is_empty());
    }

    #[test]
    fn merges_are_tracked_as_removed_objects_with_their_target_and_chains_followed() {
        let (mut g, t) = tiny_graph();
        g.drain_changes();
        g.merge_objects(t.table, t.cup).expect("merge");
        g.merge_objects(t.sofa, t.table).expect("merge again");
        let ch = g.drain_changes();
        assert_eq!(ch.objects.removed, BTreeSet::from([t.table, t.cup]));
        // The cup went into the table, which went into the sofa: both point at the sofa.
        assert_eq!(ch.merged, BTreeMap::from([(t.cup, t.sofa), (t.table, t.sofa)]));
        // An object added since the drain and merged away again is not reported.
        let fresh = g.insert_object(ObjectNode::new(
            "cushion",
            ObjectGeometry::from_aabb(*g.object(t.sofa).expect("x").bbox()),
        ));
        g.merge_objects(t.sofa, fresh).expect("merge");
        assert!(g.drain_changes().merged.is_empty());
    }

    #[test]
    fn merging_rooms_moves_objects_adjacencies_and_extent_to_the_kept_room() {
        let (mut g, t) = tiny_graph();
        let a = |x: f64| Aabb::new(Point3::new(x, 0.0, 0.0), Point3::new(x + 1.0, 1.0, 1.0));
        let hall = g.insert_room(RoomNode::new("hallway").with_extent(a(10.0)));
        let second = g.insert_room(RoomNode::new("bedroom").with_instance(3).with_extent(a(4.0)));
        g.room_mut(t.bedroom).expect("exists").extent = Some(a(5.0));
        g.add_room_adjacency(second, hall).expect("known rooms");
        g.add_room_adjacency(second, t.living).expect("known rooms");
        g.add_room_adjacency(second, t.bedroom).expect("known rooms");
        g.set_object_room(t.cup, Some(second)).expect("known");
        g.drain_changes();

        g.merge_rooms(t.bedroom, second).expect("both exist");
        assert!(!g.contains_room(second));
        assert_eq!(g.room_objects(t.bedroom).collect::<Vec<_>>(), [t.cup, t.lamp]);
        assert_eq!(g.object(t.cup).and_then(|n| n.room()), Some(t.bedroom));
        let kept = g.room(t.bedroom).expect("kept");
        assert_eq!((kept.name().as_str(), kept.extent), ("bedroom #2", Some(a(4.0).union(&a(5.0)))));
        // living-bedroom had 2 traversals and gains second's 1; second's hallway link moves; theirs goes.
        assert_eq!(
            g.room_adjacencies().collect::<Vec<_>>(),
            [((t.living, t.bedroom), 3), ((t.bedroom, hall), 1)]
        );
        let ch = g.drain_changes();
        assert_eq!(ch.rooms.removed, BTreeSet::from([second]));
        assert_eq!(ch.rooms.updated, BTreeSet::from([t.bedroom]));
        assert_eq!(ch.objects.updated, BTreeSet::from([t.cup]));
        assert_eq!(ch.room_edges.added, BTreeSet::from([(t.bedroom, hall)]));
        assert_eq!(ch.room_edges.updated, BTreeSet::from([(t.living, t.bedroom)]));

        assert!(matches!(g.merge_rooms(t.bedroom, t.bedroom), Err(GraphError::InvalidArgument(_))));
        assert!(matches!(g.merge_rooms(t.bedroom, second), Err(GraphError::UnknownRoom(_))));
    }

    #[test]
    fn rooms_membership_adjacency_and_extent() {
        let (mut g, t) = tiny_graph();
        assert_eq!(g.room_objects(t.living).collect::<Vec<_>>(), [t.sofa, t.table, t.cup]);
        assert_eq!(g.room_adjacency(t.bedroom, t.living), Some(2));
        assert!(matches!(g.add_room_adjacency(t.living, t.living), Err(GraphError::InvalidArgument(_))));
        assert!(matches!(g.set_object_room(t.cup, Some(RoomId(9))), Err(GraphError::UnknownRoom(_))));
        g.set_object_room(t.cup, Some(t.bedroom)).expect("valid");
        assert_eq!(g.room_objects(t.bedroom).collect::<Vec<_>>(), [t.cup, t.lamp]);
        let extent = g.fit_room_extent(t.living).expect("known").expect("members");
        assert_eq!(extent, g.object(t.sofa).expect("x").bbox().union(g.object(t.table).expect("x").bbox()));
        assert_eq!(g.room(t.living).and_then(|r| r.extent), Some(extent));
        g.drain_changes();
        g.remove_room(t.bedroom).expect("exists");
        assert_eq!(g.object(t.lamp).and_then(|n| n.room()), None);
        assert_eq!(g.room_adjacencies().count(), 0);
        let ch = g.drain_changes();
        assert_eq!(ch.objects.updated, BTreeSet::from([t.cup, t.lamp]));
        assert_eq!(ch.room_edges.removed, BTreeSet::from([(t.living, t.bedroom)]));
        assert_eq!(ch.rooms.removed, BTreeSet::from([t.bedroom]));
    }

    #[test]
    fn merge_votes_unions_and_repoints() {
        let (mut g, t) = tiny_graph();
        g.add_relation(t.sofa, "next to", t.cup, 4).expect("valid");
        g.object_mut(t.cup).expect("x").vote_label("mug", 1);
        g.object_mut(t.cup).expect("x").observations.push(observation(1, 9));
        let cup_box = *g.object(t.cup).expect("x").bbox();
        let (table_pts, cup_pts) =
            (g.object(t.table).expect("x").cloud().len(), g.object(t.cup).expect("x").cloud().len());
        g.drain_changes();
        g.merge_objects(t.table, t.cup).expect("valid merge");

        assert!(!g.contains_object(t.cup));
        let n = g.object(t.table).expect("kept");
        assert_eq!(n.label_votes().iter().collect::<Vec<_>>(), [("cup", 1), ("mug", 1), ("table", 1)]);
        assert_eq!(n.label(), "cup", "three-way tie goes to the smallest label");
        let sources: Vec<(u32, u32)> = n.sources.iter().map(|s| (*s).into()).collect();
        assert_eq!(sources, [(0, 2), (1, 0)]);
        assert_eq!(n.observations.len(), 1);
        assert_eq!(n.cloud().len(), table_pts + cup_pts, "distinct voxels survive");
        assert!(n.bbox().max.z > 0.26, "box grew to hold the cup");
        assert_eq!(n.room(), Some(t.living));
        // Relations: cup->table dropped (self-loop), lamp->cup now lamp->table, sofa's two merged.
        assert!(g.relation(t.table, t.table).is_none());
        let lamp = g.relation(t.lamp, t.table).expect("re-pointed");
        assert_eq!(lamp.predicate("on").map(|p| p.status), Some(CheckStatus::Contradicted));
        let sofa = g.relation(t.sofa, t.table).expect("merged");
        assert_eq!(sofa.predicate("next to").map(|p| p.support), Some(6));
        assert!(sofa.distance_m.is_nan(), "distances are stale after a merge");
        assert_eq!(g.num_relations(), 2);
        assert_eq!(g.relation_keys_of(t.table), [(t.sofa, t.table), (t.lamp, t.table)]);
        // Index: the cup's box now finds the table only.
        assert_eq!(g.objects_near(&cup_box, 0.0), [t.table]);
        assert_eq!(g.room_objects(t.living).collect::<Vec<_>>(), [t.sofa, t.table]);
        let ch = g.drain_changes();
        assert_eq!(ch.objects.updated, BTreeSet::from([t.table]));
        assert_eq!(ch.objects.removed, BTreeSet::from([t.cup]));
        assert_eq!(ch.edges.removed, BTreeSet::from([(t.cup, t.table), (t.lamp, t.cup), (t.sofa, t.cup)]));
        assert_eq!(ch.edges.added, BTreeSet::from([(t.lamp, t.table)]));
        assert_eq!(ch.edges.updated, BTreeSet::from([(t.sofa, t.table)]));
        g.refresh_relation_distances(t.table).expect("known");
        assert!(g.relation(t.sofa, t.table).expect("x").closest_distance_m.is_finite());

        assert!(matches!(g.merge_objects(t.table, t.table), Err(GraphError::InvalidArgument(_))));
        assert!(matches!(g.merge_objects(t.table, t.cup), Err(GraphError::UnknownObject(_))));
    }

    #[test]
    fn merge_caps_clouds_and_handles_objects_without_points() {
        let config = GraphConfig { max_points_per_object: 100, ..Default::default() };
        let mut g = SceneGraph::new(config).expect("valid");
        let up = g.config().world_up;
        let a =
            g.insert_object(ObjectNode::from_cloud("a", grid_cloud([0.0; 3], 4, [9, 9, 9]), up).expect("f"));
        let b = g.insert_object(
            ObjectNode::from_cloud("a", grid_cloud([0.3, 0.0, 0.0], 4, [9, 9, 9]), up).expect("f"),
        );
        g.merge_objects(a, b).expect("valid");
        let n = g.object(a).expect("kept");
        assert!(n.cloud().len() <= 100);
        assert_eq!(n.label_votes().count("a"), 2);
        assert!(n.bbox().max.x > 0.4);
        // No points on one side: boxes are unioned.
        let c =
            g.insert_object(ObjectNode::new("c", ObjectGeometry::from_aabb(cube_box([5.0, 0.0, 0.0], 0.5))));
        g.merge_objects(c, a).expect("valid");
        let n = g.object(c).expect("kept");
        assert!(n.bbox().min.x < 0.1 && n.bbox().max.x > 5.4, "{:?}", n.bbox());
        assert!(n.gravity_box().is_some(), "refit to both boxes' corners");
        assert_eq!(g.objects_near(&cube_box([2.5, 0.0, 0.0], 0.01), 0.0), [c]);
    }

    #[test]
    fn geometry_updates_move_the_object_in_the_index() {
        let (mut g, t) = tiny_graph();
        let far = grid_cloud([20.0, 20.0, 0.0], 3, [1, 1, 1]);
        g.drain_changes();
        g.update_object_geometry(t.sofa, &far).expect("valid");
        assert_eq!(g.objects_near(&cube_box([20.05, 20.05, 0.05], 0.01), 0.0), [t.sofa]);
        assert!(!g.objects_near(&cube_box([0.1, 0.1, 0.1], 0.01), 0.0).contains(&t.sofa));
        assert!(g.object(t.sofa).expect("x").centroid().x > 20.0);
        let ch = g.drain_changes();
        assert_eq!(ch.objects.updated, BTreeSet::from([t.sofa]));
        assert_eq!(ch.edges.updated, BTreeSet::from([(t.sofa, t.table)]));
        let nan = PointCloud::from_points(vec![Point3::new(f32::NAN, 0.0, 0.0)]);
        assert!(matches!(g.update_object_geometry(t.sofa, &nan), Err(GraphError::InvalidArgument(_))));
        assert!(g.object(t.sofa).expect("x").centroid().x > 20.0, "failed update changes nothing");
    }

    #[test]
    fn change_tracking_reports_net_changes() {
        let (mut g, t) = tiny_graph();
        let first = g.drain_changes();
        assert_eq!(first.objects.added.len(), 4);
        assert_eq!(first.rooms.added, BTreeSet::from([t.living, t.bedroom]));
        assert_eq!(first.edges.added.len(), 3);
        assert_eq!(first.room_edges.added, BTreeSet::from([(t.living, t.bedroom)]));
        assert!(first.objects.updated.is_empty(), "updates of new objects are folded into added");
        assert!(first.building_updated);
        assert!(g.drain_changes().is_empty());
        let x = g.insert_object(ObjectNode::new("x", ObjectGeometry::from_aabb(cube_box([9.0; 3], 0.1))));
        g.add_relation(x, "near", t.sofa, 1).expect("valid");
        g.remove_object(x);
        g.remove_relation(t.sofa, t.table);
        g.add_relation(t.sofa, "near", t.table, 1).expect("valid");
        g.room_mut(t.living).expect("x").room_type = "lounge".into();
        let ch = g.drain_changes();
        assert!(ch.objects.is_empty(), "added then removed is no change: {ch:?}");
        assert_eq!(ch.edges.updated, BTreeSet::from([(t.sofa, t.table)]));
        assert!(ch.edges.added.is_empty() && ch.edges.removed.is_empty());
        assert_eq!(ch.rooms.updated, BTreeSet::from([t.living]));
    }

    #[derive(Debug, Clone)]
    enum Op {
        Insert([f64; 3], f64),
        Remove(usize),
        Merge(usize, usize),
        Move(usize, [f64; 3], f64),
    }

    fn op() -> impl Strategy<Value = Op> {
        let center = (-10.0f64..10.0, -10.0f64..10.0, -2.0f64..2.0).prop_map(|(x, y, z)| [x, y, z]);
        prop_oneof![
            3 => (center.clone(), 0.01f64..2.0).prop_map(|(c, h)| Op::Insert(c, h)),
            1 => (0usize..64).prop_map(Op::Remove),
            1 => (0usize..64, 0usize..64).prop_map(|(a, b)| Op::Merge(a, b)),
            1 => (0usize..64, center, 0.01f64..1.0).prop_map(|(i, c, h)| Op::Move(i, c, h)),
        ]
    }

    proptest! {
        #[test]
        fn objects_near_matches_brute_force_under_edits(
            ops in proptest::collection::vec(op(), 1..60),
            queries in proptest::collection::vec(((-12.0f64..12.0, -12.0f64..12.0, -3.0f64..3.0), 0.0f64..3.0, 0.0f64..1.5), 1..10),
        ) {
            let mut g = SceneGraph::default();
            let pick = |g: &SceneGraph, i: usize| g.object_ids().nth(i % g.num_objects().max(1));
            for op in ops {
                match op {
                    Op::Insert(c, h) => {
                        g.insert_object(ObjectNode::new("o", ObjectGeometry::from_aabb(cube_box(c, h))));
                    }
                    Op::Remove(i) => {
                        if let Some(id) = pick(&g, i) { g.remove_object(id); }
                    }
                    Op::Merge(a, b) => {
                        if let (Some(a), Some(b)) = (pick(&g, a), pick(&g, b)) && a != b {
                            g.merge_objects(a, b).expect("valid merge");
                        }
                    }
                    Op::Move(i, c, h) => {
                        if let Some(id) = pick(&g, i) {
                            g.set_object_geometry(id, ObjectGeometry::from_aabb(cube_box(c, h))).expect("known");
                        }
                    }
                }
            }
            for ((x, y, z), h, margin) in queries {
                let q = cube_box([x, y, z], h);
                let expected: Vec<ObjectId> = g
                    .objects()
                    .filter(|(_, n)| boxes_overlap(n.bbox(), &q.inflated(margin)))
                    .map(|(id, _)| id)
                    .collect();
                prop_assert_eq!(g.objects_near(&q, margin), expected);
            }
        }
    }
}
