//! Evaluation of a built zing3d 3D scene graph against ground truth: reviewer annotations of real
//! sequences, or the exact truth of a synthetic scene.
//!
//! # Concepts
//! - **Ground truth.** A reviewer annotates chunks of frames as an ideal VLM would (`chunk_NN.json`,
//!   read with [`load_reference_chunks`] as [`zing3d_scene2d::SceneGraph2d`]) and writes an [`Inventory`]
//!   (`inventory.json`) saying which chunk objects `(chunk, id)` are one physical object, named by a
//!   **gid**. The pipeline records on every graph object the chunk objects it was merged from
//!   ([`zing3d_graph::ObjectNode::sources`]), so graph objects map to gids without any geometry.
//! - **Node metrics** ([`evaluate_inventory`] -> [`InventoryReport`]): per graph object the gids it
//!   maps to and a verdict ([`ObjectVerdict`]: correct, duplicate, wrong merge, spurious); per gid the
//!   graph objects holding it, primary first; duplicates, missed gids, unassigned members, node
//!   precision and recall. These are the paper's (Table I) node precision and duplicates per scene.
//! - **Geometric agreement** ([`centroid_box_agreement`] -> [`GidAgreement`]): does each graph object's
//!   centroid project into the reviewer's 2D boxes of the members it holds? This checks the 3D
//!   placement against an annotation made without any 3D.
//! - **Edges** ([`relation_check`]): the graph's check status for a ground-truth relation between two
//!   gids, the raw material of edge precision; [`reference_edge_checks`] does it for every reviewer
//!   relation of the chunks.
//! - **Scene truth.** A synthetic-scene generator knows every object exactly and writes
//!   [`SceneTruth`] (`truth.json`): instance ids, labels with synonyms, rooms, oriented boxes
//!   ([`TruthBox`]), surface centroids, viewpoint-free relations. [`evaluate_truth`] matches graph
//!   nodes to truth objects by 3D overlap (the share of a node's cloud inside a truth box) and a
//!   compatible label ([`labels_compatible`]: same head noun or name, synonyms included), and returns a
//!   [`TruthReport`]: node precision, duplicates, wrong merges, recall, room precision, edge precision
//!   judged against the truth's relations and boxes, centroid errors and box IoU, with a verdict per
//!   node, truth object and edge. Rooms are scored as a layer too: graph rooms matched to truth rooms
//!   one-to-one by the polygon IoU of their floor outlines, doorways by position, objects in their
//!   rooms, room types and storeys. [`truth_table`] prints scenes as the paper's Table I.
//!
//! `docs/eval.md` defines every metric precisely.
//!
//! # Implementation
//! All functions are pure over borrowed inputs; only [`Inventory::load`], [`SceneTruth::load`] and
//! [`load_reference_chunks`] read files. Iteration follows graph object ids, inventory and truth order,
//! and ties are broken by id, so reports are deterministic. Truth boxes are the geometry crate's
//! [`zing3d_geometry::GravityBox`] about the truth's up axis ([`TruthBox::to_gravity_box`]).
//! Boxes are converted with the VLM crate's [`zing3d_scene2d::pixel_box_from_model`] in Gemini's
//! convention; projection uses [`zing3d_geometry::PinholeIntrinsics::project`] with
//! `world_from_camera` poses in OpenCV camera axes.
//!
//! ```
//! use nalgebra::Point3;
//! use zing3d_geometry::Aabb;
//! use zing3d_graph::{GraphConfig, ObjectGeometry, ObjectNode, SceneGraph};
//! use zing3d_eval::{Inventory, evaluate_inventory};
//!
//! let inventory = Inventory::from_json_str(
//!     r#"{"objects": [{"gid": "G1", "label": "chair", "members": [[0, 1], [1, 1]]}]}"#,
//! )?;
//! let mut graph = SceneGraph::new(GraphConfig::default()).expect("default config");
//! let geometry = ObjectGeometry::from_aabb(Aabb::new(Point3::origin(), Point3::new(0.5, 0.5, 1.0)));
//! graph.insert_object(ObjectNode::new("chair", geometry).with_source(0, 1));
//! graph.insert_object(ObjectNode::new("chair", geometry).with_source(1, 1));
//! let report = evaluate_inventory(&graph, &inventory);
//! assert_eq!(report.duplicates, 1);
//! assert_eq!(report.node_precision, 0.5);
//! assert!(!report.is_exact());
//! println!("{report}");
//! # Ok::<(), zing3d_eval::EvalError>(())
//! ```
#![deny(missing_docs)]

mod agreement;
mod chunks;
mod error;
mod inventory;
mod relation;
mod report;
mod truth;
mod truth_eval;

#[cfg(test)]
mod fixtures;

pub use agreement::{
    BoxTest, BoxTestOutcome, DEFAULT_GROW_FRACTION, GidAgreement, cameras_from_dataset,
    centroid_box_agreement, grown_box,
};
pub use chunks::load_reference_chunks;
pub use error::{EvalError, Result};
pub use inventory::{Inventory, InventoryObject};
pub use relation::{EdgeCheck, reference_edge_checks, relation_check};
pub use report::{GidMatch, InventoryReport, ObjectMatch, ObjectVerdict, evaluate_inventory};
pub use truth::{
    SCENE_TRUTH_FORMAT, SCENE_TRUTH_VERSION, SceneTruth, TruthBox, TruthChange, TruthChangeKind,
    TruthDoorway, TruthFloor, TruthObject, TruthRelation, TruthRoom, TruthStair, box_gap_m,
};
pub use truth_eval::{
    DEFAULT_BOX_MARGIN_M, DEFAULT_CONTACT_MAX_M, DEFAULT_DOORWAY_MAX_M, DEFAULT_MIN_MATCH_SHARE,
    DEFAULT_NEAR_MAX_M, DEFAULT_STOREY_GAP_M, DEFAULT_VERTICAL_TOLERANCE_M, DEFAULT_WRONG_MERGE_SHARE,
    EdgeDetail, EdgeVerdict, LabelRule, NodeDetail, NodeVerdict, RoomDetail, TruthDetail, TruthEvalConfig,
    TruthReport, TruthShare, TruthStatus, evaluate_truth, head_noun, labels_compatible, normalize_label,
    singular, truth_table,
};
