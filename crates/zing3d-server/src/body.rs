//! The API's JSON bodies, as types: what each route answers (`docs/serve.md` documents them). Items of
//! the graph inside them (a change's objects and edges, the graph, the view model) are the graph
//! crate's own JSON, carried verbatim as [`RawValue`]s.

use serde::Serialize;
use serde_json::value::RawValue;
use zing3d_graph::{ObjectId, RoomId};

use crate::session::SessionState;

/// `{"error": {...}}`: every error answer.
#[derive(Debug, Serialize)]
pub struct ErrorBody<'a> {
    /// The error.
    pub error: ErrorDetail<'a>,
}

/// An error's status, code and message.
#[derive(Debug, Serialize)]
pub struct ErrorDetail<'a> {
    /// The HTTP status, e.g. 422.
    pub status: u16,
    /// The status's name in snake case, e.g. `unprocessable_entity`.
    pub code: String,
    /// What went wrong, for people.
    pub message: &'a str,
}

/// `GET /healthz`.
#[derive(Debug, Serialize)]
pub struct Health {
    /// Always `ok`.
    pub status: &'static str,
    /// The zing3d version.
    pub version: &'static str,
    /// Sessions the service holds.
    pub sessions: usize,
}

/// `GET /api/v1/sessions`.
#[derive(Debug, Serialize)]
pub struct SessionList {
    /// Every session's summary, oldest first.
    pub sessions: Vec<SessionSummary>,
}

/// Where a session's frames come from, as the summary names it.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum SourceKind {
    /// Frames posted by a client.
    Frames,
    /// A dataset on the server's disk.
    Dataset,
    /// A graph file served read-only.
    Graph,
    /// Stored settings that no longer read.
    Unreadable,
}

/// `GET /api/v1/sessions/{id}`, the `progress` event, the answer of `POST .../sessions` and
/// `.../finish`: a session's progress.
#[derive(Debug, Clone, Serialize)]
pub struct SessionSummary {
    /// Its id.
    pub id: String,
    /// A name for people.
    pub name: String,
    /// When it was created, RFC 3339.
    pub created_at: String,
    /// Its state.
    pub state: SessionState,
    /// Where its frames come from.
    pub source: SourceKind,
    /// Frames per chunk.
    pub chunk_size: usize,
    /// Every n-th posted frame is mapped.
    pub stride: usize,
    /// The graph version: chunks handled.
    pub version: u64,
    /// Objects in the graph.
    pub objects: usize,
    /// Rooms in the graph.
    pub rooms: usize,
    /// Object-object relations in the graph with a predicate not contradicted (what the exports and
    /// the viewer count).
    pub relations: usize,
    /// Why the session could not be restored when the server started (it is then `failed`, maps
    /// nothing, and can be deleted); absent otherwise.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub error: Option<String>,
    /// The session whose graph this one continues (its next visit).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub continues: Option<String>,
    /// Frames and chunks (absent for a graph served read-only).
    #[serde(flatten)]
    pub live: Option<LiveProgress>,
}

/// The answer of `POST .../retry`: the failed chunks handed to the VLM workers again, and the
/// session's progress.
#[derive(Debug, Clone, Serialize)]
pub struct RetryBody {
    /// Chunks tried again (failed chunks already being tried are not listed).
    pub retrying: Vec<u64>,
    /// The session's progress.
    pub session: SessionSummary,
}

/// The frames and chunks of a session that maps.
#[derive(Debug, Clone, Serialize)]
pub struct LiveProgress {
    /// Frames received.
    pub frames_received: u64,
    /// Frames the stride kept.
    pub frames_kept: u64,
    /// The `seq` the next frame takes (a client continues from it).
    pub next_seq: u64,
    /// Chunks handed to the VLM workers.
    pub chunks_dispatched: u64,
    /// Chunks applied to the graph.
    pub chunks_applied: u64,
    /// Chunks whose latest try failed (each failure made a version with no change); their images are
    /// kept, and `POST .../retry` (or a restart) tries them again.
    pub chunks_failed: u64,
    /// Failed chunks being tried again (`POST .../retry`, or on a restart).
    pub chunks_retrying: u64,
    /// Chunks handed to the workers and not applied yet.
    pub chunks_pending: u64,
    /// All chunks, once the session is finished (`null` before).
    pub chunks_total: Option<u64>,
    /// No more frames come.
    pub finished: bool,
    /// One line per failed chunk, `chunk N: why`.
    pub failures: Vec<String>,
    /// Frames of the dataset a dataset session reads (`null` for posted frames).
    pub dataset_frames: Option<usize>,
    /// The newest frame's camera position, world frame, metres (the translation of its
    /// `world_from_camera`); absent before any frame with a pose.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub camera_in_world: Option<[f64; 3]>,
}

/// `POST .../frames`: the frame's row is committed.
#[derive(Debug, Clone, Serialize)]
#[serde(untagged)]
pub enum FrameReply {
    /// A new frame.
    Stored {
        /// Its position in the stream.
        seq: u64,
        /// Its name.
        name: String,
        /// Whether the stride kept it for mapping.
        kept: bool,
        /// The chunk it is in, when kept.
        chunk: Option<u64>,
        /// Always true: the row is committed.
        durable: bool,
    },
    /// A retried frame whose `seq` was already stored.
    Duplicate {
        /// Its position in the stream.
        seq: u64,
        /// Always true.
        duplicate: bool,
        /// Always true: the row was committed before.
        durable: bool,
    },
}

/// `GET .../graph`: `{"version": V, "graph": <graph.json>}`.
#[derive(Debug, Serialize)]
pub struct GraphBody<'a> {
    /// The graph version.
    pub version: u64,
    /// `graph.json`.
    pub graph: &'a RawValue,
}

/// `GET .../view-model`: what the viewer draws.
#[derive(Debug, Serialize)]
pub struct ViewModelBody<'a> {
    /// The graph version.
    pub version: u64,
    /// The viewer's model.
    pub model: &'a RawValue,
}

/// `GET .../map`: the traversability map in the ROS `map_server` convention.
#[derive(Debug, Serialize)]
pub struct MapBody {
    /// The graph version it was made from.
    pub version: u64,
    /// Metres per cell.
    pub resolution_m: f64,
    /// `map.yaml` (its image is `map.pgm`).
    pub yaml: String,
    /// `map.pgm`, base64.
    pub pgm_base64: String,
}

/// Added, updated and removed items of one kind: the added and updated ones as `graph.json` writes them
/// (at the newest version), the removed ones by key.
#[derive(Debug, Clone, Serialize)]
pub struct ItemChanges<K> {
    /// Items that are new.
    pub added: Vec<Box<RawValue>>,
    /// Items that changed.
    pub updated: Vec<Box<RawValue>>,
    /// Keys of the items that are gone: ids, or `[source, target]` for edges.
    pub removed: Vec<K>,
}

impl<K> Default for ItemChanges<K> {
    fn default() -> Self {
        Self { added: Vec::new(), updated: Vec::new(), removed: Vec::new() }
    }
}

/// An object the engine found to be the same physical object as another.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
pub struct Merge {
    /// The absorbed object (also in `removed`).
    pub from: ObjectId,
    /// The object it is part of now.
    pub into: ObjectId,
}

/// The objects' changes, with the merges.
#[derive(Debug, Clone, Default, Serialize)]
pub struct ObjectChanges {
    /// Objects that are new.
    pub added: Vec<Box<RawValue>>,
    /// Objects that changed.
    pub updated: Vec<Box<RawValue>>,
    /// Ids of objects that are gone.
    pub removed: Vec<ObjectId>,
    /// Removed objects that were merged into another.
    pub merged: Vec<Merge>,
}

/// A net change of the graph, per kind of item.
#[derive(Debug, Clone, Default, Serialize)]
pub struct NetChangeBody {
    /// Objects.
    pub objects: ObjectChanges,
    /// Object-object relations, keyed `[subject, object]`.
    pub relations: ItemChanges<(ObjectId, ObjectId)>,
    /// Rooms.
    pub rooms: ItemChanges<RoomId>,
    /// Room adjacencies, keyed `[smaller, larger]`.
    pub room_edges: ItemChanges<(RoomId, RoomId)>,
    /// Whether the building node changed.
    pub building_updated: bool,
    /// What changed in the scene itself between visits (the objects named are also in
    /// `objects.updated` or `objects.added`, with their state).
    pub scene: SceneBody,
}

/// Changes of the scene itself: objects that went, came back, moved or appeared.
#[derive(Debug, Clone, Default, Serialize)]
pub struct SceneBody {
    /// Objects marked removed (later views saw through where they were).
    pub removed: Vec<ObjectId>,
    /// Objects marked removed before and seen in place again.
    pub present_again: Vec<ObjectId>,
    /// Moves linked: the node at the old place and the node at the new one.
    pub moved: Vec<Move>,
    /// Objects that appeared where an earlier visit saw free floor.
    pub added: Vec<ObjectId>,
    /// Old places whose move, reported before these versions, was undone (the node points nowhere).
    pub moves_undone: Vec<ObjectId>,
    /// Objects reported added before these versions that are not any more (one moved there).
    pub added_withdrawn: Vec<ObjectId>,
}

/// One object found at a new place.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
pub struct Move {
    /// Its node at the old place (marked removed).
    pub from: ObjectId,
    /// Its node at the new place.
    pub to: ObjectId,
}

/// `GET .../changes?since=V`: the net change from version `since` to `version`.
#[derive(Debug, Clone, Serialize)]
pub struct ChangesBody {
    /// The version the client had.
    pub since: u64,
    /// The newest version.
    pub version: u64,
    /// What changed between them.
    #[serde(flatten)]
    pub change: NetChangeBody,
}

/// The `change` event: one version's change.
#[derive(Debug, Clone, Serialize)]
pub struct ChangeEvent {
    /// The version.
    pub version: u64,
    /// The chunk that made it.
    pub chunk: u64,
    /// Live, or replayed from the log.
    #[serde(flatten)]
    pub origin: EventOrigin,
    /// What changed.
    #[serde(flatten)]
    pub change: NetChangeBody,
}

/// Whether a `change` event is sent as its version is made or replayed from the log.
#[derive(Debug, Clone, Serialize)]
#[serde(untagged)]
pub enum EventOrigin {
    /// Sent as the version was made.
    Live {
        /// Why the chunk failed, when it did (`null` otherwise).
        failed: Option<String>,
    },
    /// Read back from the log (a subscriber that connected late or fell behind).
    Replayed {
        /// Always true.
        replayed: bool,
    },
}
