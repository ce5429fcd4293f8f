//! The room layer: which room a chunk and each of its objects hang under, how rooms grow, join and
//! are tidied. Every room rule of the engine is here (docs/mapping.md, step 1).
//!
//! Once the structure model has a floor (and `rooms.from_map` is on, the default), the rooms are the
//! regions of the floor plan ([`regions`]: the segmentation, [`layout`]: regions made rooms, with
//! doorways and votes on their types). Before that, and with it off, the rules below make rooms
//! from the VLM's room types and the camera positions:
//!
//! - **Placing a chunk**: the chunk's room type names the room; a chunk joins the room of that type
//!   whose extent lies within `rooms.join_distance_m` of its mean camera position, or founds a new one.
//!   Consecutive chunks in different rooms make the rooms adjacent (a traversal).
//! - **Placing an object**: under the chunk's room, or, when the VLM gave the object a room type of its
//!   own, under the room of that type near the object.
//! - **Growing**: rooms grow with their chunks' cameras and their objects' boxes.
//! - **Tidying**, at the end of a chunk: a founded chunk room none of its objects went to is undone;
//!   rooms of one type that grew into each other are joined; rooms left with nothing that the cameras
//!   never stood in are dropped; instance numbers are made consecutive again.

use std::collections::BTreeSet;

pub(crate) mod layout;
pub(crate) mod regions;
pub(crate) mod storeys;

use zing3d_geometry::nalgebra::{Point3, Vector3};
use zing3d_geometry::{Aabb, Frame, GravityBox, WorldUp};
use zing3d_graph::{ObjectId, RoomId, RoomNode, SceneGraph};
use zing3d_scene2d::normalize_room_type;

use crate::config::RoomConfig;
use crate::error::Result;

/// How far room extents are grown before their footprints are compared, metres: a room known only
/// from a straight camera path has an extent with no area.
const ROOM_FOOTPRINT_MARGIN_M: f64 = 0.05;

/// Where a chunk stands.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct ChunkRoom {
    /// The chunk's room.
    pub room: RoomId,
    /// Whether this chunk founded it.
    pub founded: bool,
    /// The chunk's mean camera position, world frame.
    pub camera_mean: Point3<f64>,
}

/// What tidying did at the end of a chunk.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) struct Tidied {
    /// The chunk's room after tidying (the previous chunk's room when its own was undone, the kept
    /// room when it was joined).
    pub chunk_room: RoomId,
    /// Rooms joined into another.
    pub merged: usize,
    /// Rooms dropped.
    pub dropped: usize,
}

/// The room layer of a graph, with its settings.
pub(crate) struct Rooms<'a> {
    /// The graph whose rooms change.
    pub graph: &'a mut SceneGraph,
    /// Settings.
    pub config: &'a RoomConfig,
}

impl Rooms<'_> {
    /// The chunk's room (from the room type and where the camera was), grown by the camera positions
    /// and joined to the previous chunk's room (`previous`).
    pub(crate) fn place_chunk(
        &mut self,
        room_type: &str,
        frames: &[Frame],
        previous: Option<RoomId>,
    ) -> Result<ChunkRoom> {
        let cameras: Vec<Point3<f64>> =
            frames.iter().map(|f| Point3::from(f.world_from_camera.translation.vector)).collect();
        let camera_mean = Point3::from(
            cameras.iter().map(|p| p.coords).sum::<Vector3<f64>>() / cameras.len().max(1) as f64,
        );
        let rooms_before = self.graph.num_rooms();
        let room = self.resolve(room_type, &camera_mean)?;
        let founded = self.graph.num_rooms() > rooms_before;
        self.grow(room, &cameras);
        if let Some(last) = previous
            && last != room
        {
            self.graph.add_room_adjacency(last, room)?;
        }
        Ok(ChunkRoom { room, founded, camera_mean })
    }

    /// Hangs an object under its room: the chunk's room, or, when the object's own room type
    /// (`object_room_type`, empty for none) differs from the chunk's, a room of that type near it.
    pub(crate) fn place_object(
        &mut self,
        id: ObjectId,
        object_room_type: &str,
        chunk_room_type: &str,
        chunk: &ChunkRoom,
    ) -> Result<()> {
        let room_type = if object_room_type.trim().is_empty() { chunk_room_type } else { object_room_type };
        let room = if normalize_room_type(room_type) == normalize_room_type(chunk_room_type) {
            chunk.room
        } else {
            let c = self.graph.object(id).map(|o| o.centroid()).unwrap_or(chunk.camera_mean);
            self.resolve(room_type, &c)?
        };
        self.graph.set_object_room(id, Some(room))?;
        Ok(())
    }

    /// The room of type `room_type` around `position`: an existing one within the join distance, or a
    /// new one.
    pub(crate) fn resolve(&mut self, room_type: &str, position: &Point3<f64>) -> Result<RoomId> {
        let t = normalize_room_type(room_type);
        let mut best: Option<(f64, RoomId)> = None;
        let mut same_type = 0u32;
        for (id, room) in self.graph.rooms() {
            if room.room_type != t {
                continue;
            }
            same_type += 1;
            let d = room.extent.map_or(f64::INFINITY, |e| e.distance_to_point(position));
            if best.is_none_or(|(bd, _)| d < bd) {
                best = Some((d, id));
            }
        }
        match best {
            Some((d, id)) if d <= self.config.join_distance_m => Ok(id),
            _ => Ok(self.graph.try_insert_room(RoomNode::new(&t).with_instance(same_type + 1))?),
        }
    }

    /// Grows a room's extent by points (camera positions).
    pub(crate) fn grow(&mut self, room: RoomId, points: &[Point3<f64>]) {
        let Some(first) = points.first() else { return };
        let mut b = Aabb::new(*first, *first);
        for p in points {
            b = b.union(&Aabb::new(*p, *p));
        }
        if let Some(r) = self.graph.room_mut(room) {
            r.extent = Some(r.extent.map_or(b, |e| e.union(&b)));
        }
    }

    /// Refreshes the extents of the rooms of the touched objects with their objects' boxes.
    pub(crate) fn grow_with_objects(&mut self, touched: &BTreeSet<ObjectId>) {
        let rooms: BTreeSet<RoomId> =
            touched.iter().filter_map(|id| self.graph.object(*id).and_then(|o| o.room())).collect();
        for room in rooms {
            let boxes: Vec<Aabb> = self
                .graph
                .room_objects(room)
                .filter_map(|id| self.graph.object(id).map(|o| *o.bbox()))
                .filter(|b| b.min.iter().chain(b.max.iter()).all(|v| v.is_finite()))
                .collect();
            if let Some(r) = self.graph.room_mut(room) {
                for b in boxes {
                    r.extent = Some(r.extent.map_or(b, |e| e.union(&b)));
                }
            }
        }
    }

    /// The end of a chunk for the rooms. A room this chunk founded that none of its objects went to
    /// is dropped, and the chunk counts as still in the previous chunk's room (`previous`): a room
    /// type alone, with no object in it, does not found a room (the model named the room the camera
    /// looked into, or erred). Then it joins the rooms that grew into each other, drops the rooms left
    /// with nothing, and makes the instance numbers of the types it changed consecutive again.
    pub(crate) fn tidy(
        &mut self,
        chunk: &ChunkRoom,
        previous: Option<RoomId>,
        touched: &BTreeSet<ObjectId>,
    ) -> Result<Tidied> {
        let mut types = BTreeSet::new();
        let mut chunk_room = chunk.room;
        let mut unfounded = 0usize;
        if let Some(previous) = previous
            && chunk.founded
            && previous != chunk_room
            && self.graph.contains_room(previous)
            && self.graph.room_objects(chunk_room).next().is_none()
            && let Some(room) = self.graph.remove_room(chunk_room)
        {
            types.insert(room.room_type);
            chunk_room = previous;
            unfounded = 1;
        }
        let merges = self.join_overlapping(chunk_room, touched)?;
        let chunk_room =
            merges.iter().fold(chunk_room, |room, &(keep, gone)| if room == gone { keep } else { room });
        types.extend(
            merges.iter().filter_map(|(keep, _)| self.graph.room(*keep).map(|r| r.room_type.clone())),
        );
        let dropped = self.drop_abandoned(chunk_room);
        types.extend(dropped.iter().cloned());
        for t in types {
            let ids: Vec<RoomId> =
                self.graph.rooms().filter(|(_, r)| r.room_type == t).map(|(id, _)| id).collect();
            for (n, id) in (1u32..).zip(ids) {
                if self.graph.room(id).is_some_and(|r| r.instance != Some(n))
                    && let Some(r) = self.graph.room_mut(id)
                {
                    r.instance = Some(n);
                }
            }
        }
        Ok(Tidied { chunk_room, merged: merges.len(), dropped: unfounded + dropped.len() })
    }

    /// Joins rooms of one type that have grown into each other. A room is founded where a chunk's
    /// cameras are farther than `rooms.join_distance_m` from the rooms of its type; as the rooms grow
    /// with later chunks, one can come to lie within another. Two rooms of one type are one when at
    /// least `rooms.merge_overlap` of the smaller footprint (in the plane across up) lies in the
    /// other's. Only the chunk's room and the rooms of the objects it touched are checked against the
    /// others. The older room (lower id) is kept. Returns the merges in order, as (kept, gone).
    pub(crate) fn join_overlapping(
        &mut self,
        chunk_room: RoomId,
        touched: &BTreeSet<ObjectId>,
    ) -> Result<Vec<(RoomId, RoomId)>> {
        let mut check: BTreeSet<RoomId> =
            touched.iter().filter_map(|id| self.graph.object(*id).and_then(|o| o.room())).collect();
        check.insert(chunk_room);
        let mut merges = Vec::new();
        while let Some((keep, gone)) = self.overlapping_pair(&check) {
            self.graph.merge_rooms(keep, gone)?;
            check.remove(&gone);
            check.insert(keep);
            merges.push((keep, gone));
        }
        Ok(merges)
    }

    /// Removes the rooms that hold no object and were never a chunk's room (no adjacency: the
    /// cameras never stood in them), except `chunk_room`. Such a room was founded for one object whose
    /// chunk named another room type for it than the room it already hung under, and that object has
    /// since moved on. Returns the types of the rooms removed.
    fn drop_abandoned(&mut self, chunk_room: RoomId) -> Vec<String> {
        let adjacent: BTreeSet<RoomId> =
            self.graph.room_adjacencies().flat_map(|((a, b), _)| [a, b]).collect();
        let abandoned: Vec<RoomId> = self
            .graph
            .rooms()
            .map(|(id, _)| id)
            .filter(|id| {
                *id != chunk_room && !adjacent.contains(id) && self.graph.room_objects(*id).next().is_none()
            })
            .collect();
        abandoned.into_iter().filter_map(|id| self.graph.remove_room(id).map(|r| r.room_type)).collect()
    }

    /// The first pair (lower id, higher id) of rooms of one type, one of them in `check`, whose
    /// footprints overlap by at least `rooms.merge_overlap` of the smaller one.
    fn overlapping_pair(&self, check: &BTreeSet<RoomId>) -> Option<(RoomId, RoomId)> {
        let up = self.graph.config().world_up;
        let min_share = self.config.merge_overlap;
        let footprints: Vec<(RoomId, &str, GravityBox)> = self
            .graph
            .rooms()
            .filter_map(|(id, r)| Some((id, r.room_type.as_str(), room_footprint(&r.extent?, up)?)))
            .collect();
        for (r, room_type, a) in footprints.iter().filter(|(id, ..)| check.contains(id)) {
            for (q, other_type, b) in &footprints {
                if q == r || other_type != room_type {
                    continue;
                }
                let smaller = footprint_area(a).min(footprint_area(b));
                if smaller > 0.0 && a.footprint_overlap_area(b) / smaller >= min_share {
                    return Some(((*r).min(*q), (*r).max(*q)));
                }
            }
        }
        None
    }
}

/// A room extent as an upright box, for its footprint in the plane across up.
fn room_footprint(extent: &Aabb, up: WorldUp) -> Option<GravityBox> {
    let corners: Vec<Point3<f32>> =
        extent.inflated(ROOM_FOOTPRINT_MARGIN_M).corners().iter().map(|c| c.cast::<f32>()).collect();
    GravityBox::fit(&corners, up)
}

/// The area of a footprint, square metres (the box's half extents across up are x and y).
fn footprint_area(b: &GravityBox) -> f64 {
    4.0 * b.half_extents.x * b.half_extents.y
}

#[cfg(test)]
mod tests {
    use super::*;
    use zing3d_geometry::PointCloud;
    use zing3d_graph::{GraphConfig, ObjectNode};

    fn graph() -> SceneGraph {
        SceneGraph::new(GraphConfig::default()).unwrap()
    }

    /// A chunk room as `place_chunk` returns it.
    fn at(room: RoomId, founded: bool) -> ChunkRoom {
        ChunkRoom { room, founded, camera_mean: Point3::origin() }
    }

    fn tidied(chunk_room: RoomId, merged: usize, dropped: usize) -> Tidied {
        Tidied { chunk_room, merged, dropped }
    }

    #[test]
    fn rooms_of_one_type_that_grow_into_each_other_become_one() {
        let z = 1.5;
        let build = |cfg: &RoomConfig| {
            let mut g = graph();
            let mut r = Rooms { graph: &mut g, config: cfg };
            let a = r.resolve("bedroom", &Point3::new(0.0, 0.0, z)).unwrap();
            r.grow(a, &[Point3::new(0.0, 0.0, z), Point3::new(2.0, 1.0, z)]);
            // 4 m from the first: a room of its own, as the cameras saw it then.
            let c = r.resolve("bedroom", &Point3::new(6.0, 0.0, z)).unwrap();
            r.grow(c, &[Point3::new(6.0, 0.0, z), Point3::new(7.0, 1.0, z)]);
            let b = r.resolve("bedroom", &Point3::new(12.0, 0.0, z)).unwrap();
            // Side by side with the first once it has grown: they share a wall, not a floor.
            r.grow(b, &[Point3::new(8.0, 0.0, z), Point3::new(13.0, 1.0, z)]);
            let k = r.resolve("kitchen", &Point3::new(1.0, 0.5, z)).unwrap();
            r.grow(k, &[Point3::new(0.0, 0.0, z), Point3::new(2.0, 1.0, z)]);
            // The cameras went from one to the next: every room was a chunk's room.
            for (x, y) in [(a, c), (c, b), (b, k)] {
                r.graph.add_room_adjacency(x, y).unwrap();
            }
            // Later chunks grow the first bedroom over the second.
            r.grow(a, &[Point3::new(8.0, 3.0, z)]);
            (g, [a, c, b, k])
        };
        let cfg = RoomConfig::default();
        let (mut g, [a, c, b, k]) = build(&cfg);
        let mut r = Rooms { graph: &mut g, config: &cfg };
        assert_eq!(r.graph.num_rooms(), 4);
        assert_eq!(r.tidy(&at(c, false), None, &BTreeSet::new()).unwrap(), tidied(a, 1, 0));
        assert!(!r.graph.contains_room(c) && r.graph.contains_room(b) && r.graph.contains_room(k));
        let names: Vec<String> = r.graph.rooms().map(|(_, r)| r.name()).collect();
        assert_eq!(names, ["bedroom #1", "bedroom #2", "kitchen #1"]);
        assert_eq!(r.graph.room(b).unwrap().name(), "bedroom #2");
        // Nothing left to join; checking from the other room finds the same.
        assert!(r.join_overlapping(b, &BTreeSet::new()).unwrap().is_empty());

        let never = RoomConfig { merge_overlap: 1.01, ..RoomConfig::default() };
        let (mut g, [a, ..]) = build(&never);
        let mut r = Rooms { graph: &mut g, config: &never };
        assert!(r.join_overlapping(a, &BTreeSet::new()).unwrap().is_empty());
        assert_eq!(r.graph.num_rooms(), 4);
        let mut bad = crate::MappingConfig::default();
        bad.rooms.merge_overlap = f64::NAN;
        assert!(bad.validate().is_err());
    }

    #[test]
    fn rooms_left_with_nothing_are_dropped_but_rooms_the_cameras_stood_in_stay() {
        let cfg = RoomConfig::default();
        let mut g = graph();
        let mut r = Rooms { graph: &mut g, config: &cfg };
        let p = |x: f64| Point3::new(x, 0.0, 1.5);
        let hall = r.resolve("hallway", &p(0.0)).unwrap();
        r.grow(hall, &[p(0.0), p(1.0)]);
        let kitchen = r.resolve("kitchen", &p(6.0)).unwrap();
        r.grow(kitchen, &[p(6.0), p(7.0)]);
        r.graph.add_room_adjacency(hall, kitchen).unwrap();
        // Founded for one object said to be in an office, which has since moved to another room.
        let office = r.resolve("office", &p(20.0)).unwrap();
        let office2 = r.resolve("office", &p(40.0)).unwrap();
        let lone = r.resolve("bedroom", &p(60.0)).unwrap();
        let up = r.graph.config().world_up;
        let cloud = PointCloud::from_points(
            (0..40u8).map(|i| Point3::new(40.0 + f32::from(i) * 0.01, 0.0, 1.0)).collect(),
        );
        let chair = r.graph.insert_object(ObjectNode::from_cloud("chair", cloud, up).unwrap());
        r.graph.set_object_room(chair, Some(office2)).unwrap();
        assert_eq!(r.graph.room(office2).unwrap().name(), "office #2");

        // The hallway holds nothing but the cameras stood in it; the bedroom is this chunk's room.
        assert_eq!(r.tidy(&at(lone, false), None, &BTreeSet::new()).unwrap(), tidied(lone, 0, 1));
        assert!(!r.graph.contains_room(office));
        let names: Vec<String> = r.graph.rooms().map(|(_, r)| r.name()).collect();
        assert_eq!(names, ["hallway #1", "kitchen #1", "office #1", "bedroom #1"]);
    }

    #[test]
    fn a_chunk_room_none_of_its_objects_went_to_is_not_founded() {
        let cfg = RoomConfig::default();
        let mut g = graph();
        let mut r = Rooms { graph: &mut g, config: &cfg };
        let p = |x: f64| Point3::new(x, 0.0, 1.5);
        let up = r.graph.config().world_up;
        let cloud =
            PointCloud::from_points((0..40u8).map(|i| Point3::new(f32::from(i) * 0.01, 0.0, 1.0)).collect());
        let sofa = r.graph.insert_object(ObjectNode::from_cloud("sofa", cloud, up).unwrap());
        let living = r.resolve("living room", &p(0.0)).unwrap();
        r.graph.set_object_room(sofa, Some(living)).unwrap();
        // The next chunk says "kitchen" 10 m away, and what it saw went elsewhere.
        let kitchen = r.resolve("kitchen", &p(10.0)).unwrap();
        r.graph.add_room_adjacency(living, kitchen).unwrap();
        assert_eq!(r.tidy(&at(kitchen, true), Some(living), &BTreeSet::new()).unwrap(), tidied(living, 0, 1));
        assert!(!r.graph.contains_room(kitchen));
        assert_eq!(r.graph.room_adjacencies().count(), 0);
        // A room the chunk joined rather than founded stays, and so does the first chunk's room.
        let kitchen = r.resolve("kitchen", &p(10.0)).unwrap();
        r.graph.add_room_adjacency(living, kitchen).unwrap();
        assert_eq!(
            r.tidy(&at(kitchen, false), Some(living), &BTreeSet::new()).unwrap(),
            tidied(kitchen, 0, 0)
        );
        let hall = r.resolve("hallway", &p(30.0)).unwrap();
        assert_eq!(r.tidy(&at(hall, true), None, &BTreeSet::new()).unwrap(), tidied(hall, 0, 0));
        // A founded room that an object went to stays.
        let bath = r.resolve("bathroom", &p(50.0)).unwrap();
        r.graph.add_room_adjacency(hall, bath).unwrap();
        r.graph.set_object_room(sofa, Some(bath)).unwrap();
        assert_eq!(r.tidy(&at(bath, true), Some(hall), &BTreeSet::new()).unwrap(), tidied(bath, 0, 0));
        // The living room, now empty, stays: the cameras stood in it.
        assert!(r.graph.contains_room(living) && r.graph.contains_room(bath));
    }

    #[test]
    fn rooms_of_one_type_are_told_apart_in_space() {
        let cfg = RoomConfig::default();
        let mut g = graph();
        let mut r = Rooms { graph: &mut g, config: &cfg };
        let a = r.resolve("Bedroom", &Point3::new(0.0, 0.0, 1.5)).unwrap();
        r.grow(a, &[Point3::new(0.0, 0.0, 1.5), Point3::new(2.0, 1.0, 1.5)]);
        // Inside the first bedroom's extent, or just beside it: the same room.
        assert_eq!(r.resolve("bedroom", &Point3::new(1.0, 0.5, 1.5)).unwrap(), a);
        assert_eq!(r.resolve("bedroom ", &Point3::new(3.0, 1.0, 1.5)).unwrap(), a);
        // Ten metres away: a second bedroom; a kitchen is its own room.
        let b = r.resolve("bedroom", &Point3::new(12.0, 0.0, 1.5)).unwrap();
        assert_ne!(a, b);
        assert_eq!(r.graph.room(b).unwrap().name(), "bedroom #2");
        let k = r.resolve("kitchen", &Point3::new(1.0, 0.5, 1.5)).unwrap();
        assert!(k != a && k != b);
    }
}
