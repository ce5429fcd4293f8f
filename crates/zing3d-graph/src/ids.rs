//! Typed node ids.

use std::fmt;

use serde::{Deserialize, Serialize};

/// Id of an object node. Assigned by the graph, monotonically increasing, never reused.
/// Serialized as a plain integer.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize)]
#[serde(transparent)]
pub struct ObjectId(pub u32);

/// Id of a room node. Assigned by the graph, monotonically increasing, never reused.
/// Serialized as a plain integer.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize)]
#[serde(transparent)]
pub struct RoomId(pub u32);

impl fmt::Display for ObjectId {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "object:{}", self.0)
    }
}

impl fmt::Display for RoomId {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "room:{}", self.0)
    }
}

/// The layers of the graph, ordered by hierarchy (top first).
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Layer {
    /// The single root node.
    Building,
    /// Storeys of the building ([`crate::FloorNode`]), when the graph has a floor layer.
    Floor,
    /// Rooms of the building, each on at most one storey.
    Room,
    /// Objects, each in at most one room.
    Object,
}

/// Any node of the graph, as used by exports (`"building"`, `"floor:0"`, `"room:1"`, `"object:3"`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub enum NodeId {
    /// The building (root) node.
    Building,
    /// A storey, by its index ([`crate::FloorNode::index`], 0 the lowest).
    Floor(u32),
    /// A room.
    Room(RoomId),
    /// An object.
    Object(ObjectId),
}

impl NodeId {
    /// The layer the node belongs to.
    pub fn layer(&self) -> Layer {
        match self {
            NodeId::Building => Layer::Building,
            NodeId::Floor(_) => Layer::Floor,
            NodeId::Room(_) => Layer::Room,
            NodeId::Object(_) => Layer::Object,
        }
    }
}

impl fmt::Display for NodeId {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            NodeId::Building => f.write_str("building"),
            NodeId::Floor(k) => write!(f, "floor:{k}"),
            NodeId::Room(r) => r.fmt(f),
            NodeId::Object(o) => o.fmt(f),
        }
    }
}
