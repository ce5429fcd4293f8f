//! The zing3d 3D scene graph: a data structure, with no IO beyond (de)serialization to and from
//! caller-provided readers, writers and strings.
//!
//! # Concepts
//! - **Layers.** A [`SceneGraph`] has one building ([`BuildingNode`]) with its storeys ([`FloorNode`]) and
//!   the stairs between them ([`Stair`]), rooms ([`RoomNode`], each on at most one storey) and objects
//!   ([`ObjectNode`]), ordered by hierarchy ([`Layer`]): building -> floor -> room -> object. Each object
//!   is in at most one room; a room's members are derived from its objects.
//! - **Typed ids.** [`ObjectId`] and [`RoomId`] are assigned by the graph, increase monotonically and are
//!   never reused, not even after removal or a save/load round trip. Everything iterates in id (or key)
//!   order, so dumps and exports are deterministic.
//! - **Objects** carry a label chosen by vote ([`LabelVotes`]: most votes, ties to the smallest label),
//!   bounded descriptions and observations, the chunk-level objects they were merged from
//!   ([`ChunkSource`]), a confidence, a voxel-downsampled cloud capped in size, and its geometry
//!   ([`ObjectGeometry`]: robust centroid, axis-aligned and gravity-aligned boxes).
//! - **Edges.** Directed object-object [`Relation`]s keyed by (subject, object) hold every predicate
//!   seen with its support and a geometric-check status ([`CheckStatus`]); contradicted predicates are
//!   kept (evidence is never silently lost) but left out of default exports. Object-room membership is
//!   derived from the objects; room-room adjacency counts the robot's direct traversals.
//! - **Spatial index.** [`SceneGraph::objects_near`] answers box queries from a hash grid maintained on
//!   every insert, geometry update, merge and removal.
//! - **Change tracking.** [`SceneGraph::drain_changes`] returns the net [`GraphChanges`] since the last
//!   drain, for incremental export and viewers.
//! - **Files.** A versioned JSON format ([`SceneGraph::save_json`], [`SceneGraph::load_json`]) and exports
//!   to GraphML, networkx node-link JSON, Graphviz DOT and PLY. `docs/graph.md` documents them.
//!
//! This crate knows nothing of HTTP, VLMs, datasets or the file system: callers pass readers and writers.
//!
//! # Implementation
//! Nodes and edges live in `BTreeMap`s keyed by id; a neighbour map makes an object's relations
//! reachable without scanning all edges, so removing or merging an object costs in proportion to its
//! degree. The spatial index is a uniform grid of `spatial_cell_m` cubes in a `HashMap`, each object
//! registered in the cells its box touches. Clouds are downsampled with the geometry crate's
//! [`zing3d_geometry::voxel_downsample`], coarsened by a factor of 1.25 until under the cap.
//!
//! ```
//! use nalgebra::Point3;
//! use zing3d_geometry::{Aabb, PointCloud};
//! use zing3d_graph::{GraphConfig, ObjectNode, RoomNode, SceneGraph};
//!
//! let mut g = SceneGraph::new(GraphConfig::default())?;
//! let kitchen = g.insert_room(RoomNode::new("kitchen"));
//! let up = g.config().world_up;
//! let cloud = |x: f32| PointCloud::from_points(vec![Point3::new(x, 0.0, 0.0), Point3::new(x, 0.1, 0.5)]);
//! let cup = g.insert_object(ObjectNode::from_cloud("cup", cloud(0.0), up).expect("finite cloud"));
//! let table = g.insert_object(ObjectNode::from_cloud("table", cloud(0.3), up).expect("finite cloud"));
//! g.set_object_room(cup, Some(kitchen))?;
//! g.add_relation(cup, "on", table, 1)?;
//! let near = g.objects_near(&Aabb::new(Point3::new(0.0, 0.0, 0.0), Point3::new(0.1, 0.1, 0.1)), 0.05);
//! assert_eq!(near, [cup]);
//! let json = g.to_json_string(&Default::default())?;
//! assert!(json.starts_with(r#"{"format":"zing3d-scene-graph","version":1"#));
//! # Ok::<(), zing3d_graph::GraphError>(())
//! ```
#![deny(missing_docs)]

mod changes;
mod config;
mod error;
mod export;
mod graph;
mod ids;
mod json;
mod object;
mod relation;
mod room;
mod spatial;

#[cfg(test)]
mod fixtures;

pub use changes::{ChangeSet, GraphChanges, SceneChanges};
pub use config::GraphConfig;
pub use error::{GraphError, Result};
pub use export::{
    ExportFormat, ExportOptions, NODE_LINK_FORMAT, PlyColorMode, PlyEncoding, PlyOptions, golden_ratio_color,
    object_color,
};
pub use graph::SceneGraph;
pub use ids::{Layer, NodeId, ObjectId, RoomId};
pub use json::{FORMAT_NAME, FORMAT_VERSION, SaveOptions};
pub use object::{ChunkSource, LabelVotes, ObjectGeometry, ObjectNode, Observation, Sighting};
pub use relation::{CheckStatus, PredicateSupport, Relation};
pub use room::{BuildingNode, Doorway, FloorNode, RoomNode, RoomRegion, Stair};
pub use spatial::{MAX_CELLS_PER_OBJECT, boxes_overlap};
