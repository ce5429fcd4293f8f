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

mod absence;
mod association;
mod config;
mod confirm;
mod depth_layers;
mod error;
mod grounding;
mod lift;
mod mapper;
mod multiview;
mod relations;
mod report;
mod rooms;
mod segments;
mod structure;
#[cfg(test)]
mod test_frame;

pub use absence::AbsenceConfig;
pub use association::{
    BOX_OVERLAP_WEIGHT, CATEGORY_CLASH_FACTOR, DESCRIPTION_WEIGHT, DISTANCE_PENALTY,
    DISTANCE_PENALTY_MAX_SIZES, Evidence, ObjectUncertainty, RECENT_DESCRIPTIONS, Rule, SEEN_INSIDE_SAMPLES,
    TOP_LABELS, WITHIN_BOX_MARGIN_VOXELS,
};
pub use config::{AssociationConfig, CentroidConfig, CentroidMethod, MappingConfig, RoomConfig};
pub use confirm::ConfirmConfig;
pub use error::{MappingError, Result};
// The label similarity the engine compares labels with (`Mapper::with_similarity`), from the vocabulary.
pub use grounding::{
    BoxDepthGrounder, DepthLayerConfig, Grounder, Grounding, GroundingKind, InstanceGrounder, MaskGrounder,
    grounder,
};
pub use lift::{Integrated, LiftConfig, Lifted, LiftedView, clean, integrate, lift};
pub use mapper::Mapper;
pub use multiview::{LayerScore, MultiViewConfig, ObjectViews, Votes};
pub use relations::{RelationCheckConfig, check_predicate};
pub use report::{
    AssociationRecord, CentroidEvidence, ChunkReport, EXPLAIN_MAX_CANDIDATES, MAPPER_STATE_FORMAT,
    MAPPER_STATE_VERSION, MapperState, ObjectPreview, Outcome, Stage, StageTimings, VisitAgreement,
};
pub use rooms::layout::{CameraVote, RoomVotes, UNKNOWN_ROOM_TYPE};
pub use segments::SegmentConfig;
pub use structure::{Structure, StructureConfig, StructureState};
pub use zing3d_vocab::{HeadNounSimilarity, LabelSimilarity};
