//! The incremental 3D scene-graph engine of zing3d.
//!
//! # Concepts
//! Frames arrive in chunks. For each chunk the VLM layer gives a 2D scene graph
//! ([`zing3d_scene2d::ChunkGraph`]): objects with per-frame boxes (maybe masks) and relations. The
//! [`Mapper`] grounds every object in pixels ([`Grounder`]), lifts the pixels to a cleaned world-frame
//! cloud ([`lift`]), decides whether it is an object the graph already holds (3D overlap and label
//! similarity, [`LabelSimilarity`]), merges or inserts it, hangs it under its room, adds the relations
//! with metric distances and a geometric check ([`check_predicate`]), and merges duplicates that only
//! became evident later. The graph itself is [`zing3d_graph::SceneGraph`]. The engine takes frames
//! ([`zing3d_geometry::Frame`]) and 2D scene graphs, so it compiles neither the dataset readers nor
//! the VLM layer's HTTP stack.
//!
//! # Implementation
//! One module per stage, each with a config struct with defaults ([`MappingConfig`]). The engine is
//! deterministic: the same chunks in the same order give the same graph, and its state besides the graph
//! ([`MapperState`]) is small and serializable, so checkpoints resume exactly.
#![deny(missing_docs)]

mod association;
mod config;
mod error;
mod grounding;
mod lift;
mod mapper;
mod multiview;
mod relations;
mod semantics;
mod structure;
#[cfg(test)]
mod test_frame;

pub use association::{Evidence, ObjectUncertainty};
pub use config::{AssociationConfig, CentroidConfig, CentroidMethod, MappingConfig, RoomConfig};
pub use error::{MappingError, Result};
pub use grounding::{
    BoxDepthGrounder, DepthLayerConfig, Grounder, Grounding, GroundingKind, InstanceGrounder, MaskGrounder,
    grounder,
};
pub use lift::{Integrated, LiftConfig, Lifted, LiftedView, clean, integrate, lift};
pub use mapper::{
    AssociationRecord, CentroidEvidence, ChunkReport, MAPPER_STATE_FORMAT, MAPPER_STATE_VERSION, Mapper,
    MapperState, ObjectPreview, StageTimings,
};
pub use multiview::{LayerScore, MultiViewConfig, ObjectViews, Votes};
pub use relations::{RelationCheckConfig, check_predicate};
pub use semantics::{HeadNounSimilarity, LabelSimilarity, LabelWords, description_similarity};
pub use structure::{Structure, StructureConfig, StructureState, Traversability};
