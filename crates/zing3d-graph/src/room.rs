//! Room and building nodes.

use zing3d_geometry::Aabb;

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
}

impl RoomNode {
    /// A room of the given type with no instance number and no extent.
    pub fn new(room_type: &str) -> Self {
        Self { room_type: room_type.to_owned(), instance: None, extent: None }
    }

    /// Sets the instance number (builder style).
    pub fn with_instance(mut self, instance: u32) -> Self {
        self.instance = Some(instance);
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
}
