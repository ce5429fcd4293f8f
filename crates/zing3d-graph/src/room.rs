//! Room and building nodes.

use zing3d_geometry::Aabb;
use zing3d_geometry::nalgebra::Point3;

/// A room node. Its member objects are not stored here: they are derived from the objects' rooms (see
/// [`crate::SceneGraph::room_objects`]).
#[derive(Debug, Clone, PartialEq)]
pub struct RoomNode {
    /// Room type, e.g. "living room".
    pub room_type: String,
    /// Instance number among rooms of the same type ("bedroom #2" has `Some(2)`), when known.
    pub instance: Option<u32>,
    /// Spatial extent in the world, metres, when known (see [`crate::SceneGraph::fit_room_extent`]).
    pub extent: Option<Aabb>,
    /// The room's region of floor, when the rooms come from the map's free space (the mapping
    /// engine's room segmentation); `None` for a room known only from the VLM's room types.
    pub region: Option<RoomRegion>,
    /// The storey the room is on (an index of [`BuildingNode::floors`], 0 the lowest), when the graph
    /// has a floor layer.
    pub floor: Option<u32>,
}

/// A room's region of floor: an outline on the floor plane and its area.
#[derive(Debug, Clone, PartialEq)]
pub struct RoomRegion {
    /// The outline, world frame, metres, at floor height, counter-clockwise seen from above (no
    /// repeated first point); the floor the robot can reach in the room and what stands on it.
    pub polygon_in_world: Vec<Point3<f64>>,
    /// Floor area of the region, square metres (its cells, not the outline's simplified area).
    pub area_m2: f64,
}

/// A doorway between two rooms: the narrow passage of free floor the room segmentation split them at.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Doorway {
    /// The middle of the passage, world frame, metres, at floor height.
    pub position_in_world: Point3<f64>,
    /// Width of the passage, metres.
    pub width_m: f64,
}

impl RoomNode {
    /// A room of the given type with no instance number and no extent.
    pub fn new(room_type: &str) -> Self {
        Self { room_type: room_type.to_owned(), instance: None, extent: None, region: None, floor: None }
    }

    /// Sets the instance number (builder style).
    pub fn with_instance(mut self, instance: u32) -> Self {
        self.instance = Some(instance);
        self
    }

    /// Sets the storey (builder style).
    pub fn with_floor(mut self, floor: u32) -> Self {
        self.floor = Some(floor);
        self
    }

    /// Sets the extent (builder style).
    pub fn with_extent(mut self, extent: Aabb) -> Self {
        self.extent = Some(extent);
        self
    }

    /// Display name: the type, with `" #<instance>"` when there is an instance number.
    ///
    /// ```
    /// use zing3d_graph::RoomNode;
    /// assert_eq!(RoomNode::new("bedroom").with_instance(2).name(), "bedroom #2");
    /// assert_eq!(RoomNode::new("kitchen").name(), "kitchen");
    /// ```
    pub fn name(&self) -> String {
        match self.instance {
            Some(i) => format!("{} #{i}", self.room_type),
            None => self.room_type.clone(),
        }
    }
}

/// The building: the graph's root node.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct BuildingNode {
    /// A name for the scene (dataset sequence, site name), may be empty.
    pub name: String,
    /// The building's 2D traversability map (`map.yaml` in the ROS `map_server` convention), as a
    /// path relative to the graph file, when one was written.
    pub map: Option<String>,
    /// The storeys, lowest first (`floors[k].index == k`); empty when the graph has no floor layer
    /// (rooms known only from the VLM, or a graph written before floors).
    pub floors: Vec<FloorNode>,
    /// Stairs between storeys.
    pub stairs: Vec<Stair>,
}

/// A storey of the building: the level of its floor, and its own traversability map.
#[derive(Debug, Clone, PartialEq)]
pub struct FloorNode {
    /// 0 for the lowest storey seen, counting up.
    pub index: u32,
    /// Height of the floor along the world's up axis (the up coordinate of a point on it), metres.
    pub height_m: f64,
    /// Height of its ceiling along up, metres, when seen.
    pub ceiling_m: Option<f64>,
    /// Its traversability map (`map_<index>.yaml`), as a path relative to the graph file, when one was
    /// written.
    pub map: Option<String>,
}

impl FloorNode {
    /// Display name: "floor 0", "floor 1", ...
    pub fn name(&self) -> String {
        format!("floor {}", self.index)
    }
}

/// A flight of stairs between two storeys, as the cameras climbed it: where it leaves the lower
/// floor and where it arrives on the upper one.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Stair {
    /// The lower storey's index.
    pub lower: u32,
    /// The upper storey's index (`lower + 1` for one flight).
    pub upper: u32,
    /// The foot of the stairs on the lower floor, world frame, metres, at that floor's height.
    pub bottom_in_world: Point3<f64>,
    /// The head of the stairs on the upper floor, world frame, metres, at that floor's height.
    pub top_in_world: Point3<f64>,
    /// How often the cameras went up or down it.
    pub traversals: u32,
}

impl Stair {
    /// Length of the climb from foot to head, metres (the straight line: a lower bound of the walk).
    pub fn length_m(&self) -> f64 {
        (self.top_in_world - self.bottom_in_world).norm()
    }
}
