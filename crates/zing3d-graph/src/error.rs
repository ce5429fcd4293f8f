//! The graph crate's error type.

use crate::ids::{ObjectId, RoomId};

/// Errors raised by graph operations, (de)serialization and exports.
#[derive(Debug, thiserror::Error)]
pub enum GraphError {
    /// A configuration value outside its valid range.
    #[error("invalid graph config: {0}")]
    InvalidConfig(String),
    /// An operation named an object that is not in the graph.
    #[error("no object {0} in the graph")]
    UnknownObject(ObjectId),
    /// An operation named a room that is not in the graph.
    #[error("no room {0} in the graph")]
    UnknownRoom(RoomId),
    /// An operation named a relation (ordered pair) that is not in the graph.
    #[error("no relation {0} -> {1} in the graph")]
    UnknownRelation(ObjectId, ObjectId),
    /// A relation whose predicate is not present on the edge.
    #[error("relation {source_id} -> {target} has no predicate {predicate:?}")]
    UnknownPredicate {
        /// Subject of the relation.
        source_id: ObjectId,
        /// Object of the relation.
        target: ObjectId,
        /// The predicate asked for (normalised).
        predicate: String,
    },
    /// Every id of a layer has been handed out, so no node can be added to it: ids are never reused, and
    /// the largest id a graph assigns is `u32::MAX - 1` (the saved `next_object_id` / `next_room_id` must
    /// stay above every id). Only a loaded file that claims so many ids were used gets here.
    #[error(
        "cannot add another {layer}: every {layer} id up to {} has been handed out and ids are never reused",
        u32::MAX - 1
    )]
    IdsExhausted {
        /// The layer (`"object"` or `"room"`).
        layer: &'static str,
    },
    /// An argument that makes no sense (self-relation, empty predicate, merging an object with itself).
    #[error("invalid argument: {0}")]
    InvalidArgument(String),
    /// A file whose `format` field is not `zing3d-scene-graph`.
    #[error("not a zing3d scene graph: format is {}, expected \"zing3d-scene-graph\"", describe(.found.as_deref()))]
    WrongFormat {
        /// The format found (`None` when the field is missing or not a string).
        found: Option<String>,
    },
    /// A file of a version this build cannot read.
    #[error(
        "unsupported zing3d scene graph version {} (this build reads version {supported})",
        describe(.found.map(|v| v.to_string()).as_deref())
    )]
    UnsupportedVersion {
        /// The version found (`None` when the field is missing or not an integer).
        found: Option<u64>,
        /// The version this build reads and writes.
        supported: u32,
    },
    /// A file that is well-formed JSON of the right format and version but whose content is inconsistent
    /// (duplicate ids, edges to missing objects, ...).
    #[error("invalid scene graph file: {0}")]
    InvalidFile(String),
    /// Malformed JSON or a field of the wrong type.
    #[error("scene graph JSON: {0}")]
    Json(#[from] serde_json::Error),
    /// An IO error on a caller-provided reader or writer.
    #[error("io while {context}: {source}")]
    Io {
        /// What was being read or written.
        context: &'static str,
        /// The underlying error.
        source: std::io::Error,
    },
}

fn describe(found: Option<&str>) -> String {
    found.map_or_else(|| "missing".to_owned(), |f| format!("{f:?}"))
}

impl GraphError {
    pub(crate) fn io(context: &'static str) -> impl FnOnce(std::io::Error) -> GraphError {
        move |source| GraphError::Io { context, source }
    }
}

/// Result alias for this crate.
pub type Result<T, E = GraphError> = std::result::Result<T, E>;
