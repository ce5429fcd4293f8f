//! A mapping session: its settings, the frames it was sent, the VLM workers and the engine that applies
//! chunks in order, and the published graph readers see.
//!
//! # The life of a frame
//! 1. `POST .../frames` validates and decodes it ([`crate::frames`]), then [`Session::ingest`] writes its
//!    row (with the image bytes) to the store; the reply comes after that write, so an acknowledged frame
//!    is durable (`ingest.rs`).
//! 2. When the frames the stride keeps fill a chunk (or the session is finished with a partial one), the
//!    chunk index goes to the session's VLM workers (`concurrency` threads, like `build`'s calls in
//!    flight).
//! 3. A worker reads the chunk's frames back from the store (or the dataset), asks the VLM unless the
//!    store already has the answer, and stores the answer before it is applied (`worker.rs`).
//! 4. Answers are applied in chunk order under the engine lock: the graph's changes, the chunk record,
//!    the new engine snapshot and the release of the chunk's images are one store transaction (one
//!    graph version per chunk, failed chunks included, so every run takes the same path; a failed
//!    chunk keeps its images, to be tried again as a version of its own: `Job::Retry`). Then the new
//!    graph is published and the change is broadcast to event subscribers (`apply.rs`).
//!
//! # Restart
//! `Session::start` on a stored session rebuilds the engine from the latest snapshot, counts the stored
//! frames, and hands every complete chunk not yet applied to the workers again; stored answers are
//! reused, so a killed server continues to the graph an uninterrupted one would have built
//! (`restore.rs`).

mod apply;
mod ingest;
mod restore;
mod worker;

use std::path::PathBuf;
use std::sync::atomic::Ordering;
use std::sync::{Arc, Mutex, MutexGuard, RwLock, mpsc};

use serde::{Deserialize, Serialize};
use serde_json::value::RawValue;
use tokio::sync::broadcast;
use zing3d_datasets::{Dataset, ImageLimits};
use zing3d_geometry::PinholeIntrinsics;
use zing3d_graph::{SaveOptions, SceneGraph};
use zing3d_mapping::{Mapper, MappingConfig};
use zing3d_store::Store;
use zing3d_vlm::{VlmBackend, VlmRunner};

use crate::ServiceLimits;
use crate::body::{ChangeEvent, LiveProgress, SessionSummary, SourceKind};
use crate::changes::Items;
use crate::error::{ApiError, Result, ServerError};
use crate::metrics::Metrics;

use self::apply::{Engine, Log, Progress};
use self::ingest::Ingest;

/// Where a session's frames come from.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case", tag = "kind")]
pub enum Source {
    /// Frames posted by a client.
    Frames {
        /// The camera.
        intrinsics: PinholeIntrinsics,
        /// Units per metre of 16-bit PNG depth (1000: millimetres).
        depth_units_per_metre: f32,
    },
    /// A dataset on the server's disk, read with these options.
    Dataset {
        /// Its folder (canonical, inside the server's `--datasets` root).
        path: PathBuf,
        /// Every n-th frame.
        stride: usize,
        /// First frame.
        start: usize,
        /// Stop before this frame.
        end: Option<usize>,
        /// At most this many frames.
        max_frames: Option<usize>,
        /// How a ROS 2 bag becomes frames (the defaults for other layouts, and for sessions stored
        /// before bags were read).
        #[serde(default)]
        bag: zing3d_datasets::BagOptions,
    },
    /// A graph file served read-only.
    Graph {
        /// The file.
        path: PathBuf,
    },
    /// Stored settings that no longer read (a session that could not be restored).
    Unreadable,
}

impl Source {
    /// The kind of source, as the summary names it.
    #[must_use]
    pub fn kind(&self) -> SourceKind {
        match self {
            Self::Frames { .. } => SourceKind::Frames,
            Self::Dataset { .. } => SourceKind::Dataset,
            Self::Graph { .. } => SourceKind::Graph,
            Self::Unreadable => SourceKind::Unreadable,
        }
    }
}

/// A session's settings, as stored.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SessionSpec {
    /// A name for people.
    pub name: String,
    /// Where frames come from.
    pub source: Source,
    /// Frames per chunk.
    pub chunk_size: usize,
    /// Every n-th posted frame is mapped (datasets apply theirs when read).
    pub stride: usize,
    /// The world's up axis.
    pub world_up: [f64; 3],
    /// The VLM model, when the session chose one.
    pub vlm_model: Option<String>,
    /// VLM calls in flight.
    pub concurrency: usize,
    /// Keep images after their chunk was applied.
    pub keep_images: bool,
    /// Frames per second a dataset session is read at (none: as fast as the VLM takes them).
    pub rate_hz: Option<f64>,
    /// The session whose graph this one continues as its next visit (same world frame): its latest
    /// graph and engine state are where this session starts.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub continues: Option<String>,
    /// Frames of a chunk sent to the VLM, chosen by coverage (`zing3d build --frames-per-call`);
    /// none: every frame. The answer is spread onto the chunk's other frames for the engine.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub frames_per_call: Option<zing3d_pipeline::FramesPerCall>,
}

/// A session's state.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum SessionState {
    /// Taking frames.
    Streaming,
    /// No more frames; chunks are still being mapped.
    Finishing,
    /// Every chunk was mapped.
    Done,
    /// The engine failed; the graph holds the chunks before the failure.
    Failed,
    /// A graph served read-only.
    ReadOnly,
}

impl SessionState {
    /// The state's name (as the summary and the store spell it).
    #[must_use]
    pub fn name(self) -> &'static str {
        match self {
            Self::Streaming => "streaming",
            Self::Finishing => "finishing",
            Self::Done => "done",
            Self::Failed => "failed",
            Self::ReadOnly => "read-only",
        }
    }

    fn from_name(s: &str) -> Self {
        match s {
            "finishing" => Self::Finishing,
            "done" => Self::Done,
            "failed" => Self::Failed,
            "read-only" => Self::ReadOnly,
            _ => Self::Streaming,
        }
    }
}

/// What readers see: the graph at one version, serialized once.
#[derive(Debug)]
pub struct Published {
    /// The graph version: the number of chunks handled.
    pub version: u64,
    /// The graph.
    pub graph: Arc<SceneGraph>,
    /// `graph.json` without clouds, compact.
    pub graph_json: Box<RawValue>,
    /// Its items by kind and key, for change payloads.
    pub(crate) items: Items,
}

impl Published {
    fn new(version: u64, graph: SceneGraph) -> Result<Self> {
        let text = graph
            .to_json_string(&SaveOptions { include_clouds: false, pretty: false })
            .map_err(ServerError::graph("publishing the graph"))?;
        let items = Items::from_graph_json(&text).map_err(ServerError::json("indexing the graph"))?;
        let graph_json = RawValue::from_string(text).map_err(ServerError::json("publishing the graph"))?;
        Ok(Self { version, items, graph: Arc::new(graph), graph_json })
    }
}

/// An event for subscribers.
#[derive(Debug, Clone)]
pub enum Event {
    /// A new graph version: its number and payload.
    Change(u64, Arc<ChangeEvent>),
    /// The session's progress changed.
    Progress(Arc<SessionSummary>),
}

/// Builds a session's VLM backend when its first chunk needs the VLM.
pub(crate) type MakeBackend = Box<dyn Fn() -> std::result::Result<Arc<dyn VlmBackend>, String> + Send + Sync>;

/// What a live session needs besides the published graph.
struct Live {
    store: Arc<Store>,
    /// Started on the first chunk that needs the VLM (a restored, finished session never does, nor
    /// one whose chunks all have stored answers): its backend is built then.
    runner: std::sync::OnceLock<std::result::Result<Arc<VlmRunner>, String>>,
    backend: MakeBackend,
    vlm: zing3d_vlm::ResolvedVlmConfig,
    dataset: Option<Arc<Dataset>>,
    mapping: MappingConfig,
    /// Limits of the images of stored frames when they are decoded again.
    image_limits: ImageLimits,
    ingest: Mutex<Ingest>,
    engine: Mutex<Engine>,
    progress: Mutex<Progress>,
    /// The change log and each version's chunk, as in the store: readers never wait for a write.
    log: RwLock<Log>,
    jobs: Mutex<Option<mpsc::Sender<Job>>>,
}

/// Work for a session's VLM workers.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Job {
    /// A chunk, applied in chunk order.
    Chunk(u64),
    /// A chunk that failed, tried again: applied when its answer comes, as a version of its own.
    Retry(u64),
}

/// A session.
pub struct Session {
    /// Its id.
    pub id: String,
    /// When it was created, RFC 3339.
    pub created_at: String,
    /// Its settings.
    pub spec: SessionSpec,
    state: Mutex<SessionState>,
    published: RwLock<Arc<Published>>,
    events: broadcast::Sender<Event>,
    live: Option<Live>,
    metrics: Arc<Metrics>,
    /// Why the session could not be restored (it is then failed and maps nothing).
    broken: Option<String>,
    /// Set by `DELETE`: nothing more is mapped, recorded or stored.
    deleted: std::sync::atomic::AtomicBool,
    /// Set when the server stops: the workers take no more chunks and a dataset's reader stops (what
    /// was recorded is resumed on the next start).
    stopping: std::sync::atomic::AtomicBool,
}

impl std::fmt::Debug for Session {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Session").field("id", &self.id).field("spec", &self.spec).finish_non_exhaustive()
    }
}

fn lock<T>(m: &Mutex<T>) -> MutexGuard<'_, T> {
    m.lock().unwrap_or_else(std::sync::PoisonError::into_inner)
}

/// Everything needed to start a live session.
pub(crate) struct LiveParts {
    pub store: Arc<Store>,
    pub backend: MakeBackend,
    pub vlm: zing3d_vlm::ResolvedVlmConfig,
    pub mapping: MappingConfig,
    pub metrics: Arc<Metrics>,
    pub limits: ServiceLimits,
    /// `--datasets`: the folder a dataset session's files must lie in.
    pub datasets_root: Option<std::path::PathBuf>,
}

impl Session {
    fn live(&self) -> std::result::Result<&Live, ApiError> {
        if let Some(why) = &self.broken {
            return Err(ApiError::conflict(format!("this session could not be restored: {why}")));
        }
        self.live.as_ref().ok_or_else(|| ApiError::conflict("this session serves a graph read-only"))
    }

    /// Stops the session for good before its rows are deleted: no more frames, chunks or writes. Waits
    /// for a frame being recorded and a chunk being applied; subscribers get a last progress event and
    /// their streams end.
    pub(crate) fn stop_for_deletion(&self) {
        self.deleted.store(true, Ordering::Release);
        if let Some(live) = &self.live {
            lock(&live.jobs).take();
            drop(lock(&live.ingest));
            drop(lock(&live.engine));
        }
        self.broadcast_progress();
    }

    /// The server stops: the workers end after the chunk each is on (its answer is stored and applied),
    /// and a dataset's reader stops; the session's threads then let it go.
    pub(crate) fn stop_work(&self) {
        self.stopping.store(true, Ordering::Release);
        if let Some(live) = &self.live {
            lock(&live.jobs).take();
        }
    }

    /// Whether the server is stopping.
    pub(crate) fn is_stopping(&self) -> bool {
        self.stopping.load(Ordering::Acquire)
    }

    /// Whether `DELETE` removed the session (its threads stop at their next step).
    pub(crate) fn is_deleted(&self) -> bool {
        self.deleted.load(Ordering::Acquire)
    }

    fn dataset(&self) -> Option<&Arc<Dataset>> {
        self.live.as_ref().and_then(|l| l.dataset.as_ref())
    }

    /// The world frame a ROS 2 bag's poses were read in (none for other sources).
    pub(crate) fn world_frame(&self) -> Option<String> {
        let report = self.dataset()?.source_report()?;
        report["world_frame"].as_str().map(str::to_owned)
    }

    /// The session's state.
    pub fn state(&self) -> SessionState {
        *lock(&self.state)
    }

    fn set_state(&self, state: SessionState) {
        *lock(&self.state) = state;
        if let Some(live) = self.live.as_ref().filter(|_| !self.is_deleted()) {
            let finished = lock(&live.ingest).finished;
            if let Err(e) = live.store.set_session_state(&self.id, state.name(), finished) {
                tracing::error!(session = %self.id, "cannot record the state: {e}");
            }
        }
        self.broadcast_progress();
    }

    /// The graph readers see.
    pub fn published(&self) -> Arc<Published> {
        Arc::clone(&self.published.read().unwrap_or_else(std::sync::PoisonError::into_inner))
    }

    /// A subscription to the session's events.
    pub fn subscribe(&self) -> broadcast::Receiver<Event> {
        self.events.subscribe()
    }

    /// The session's progress, as `GET /api/v1/sessions/{id}` sends it.
    pub fn summary(&self) -> SessionSummary {
        let p = self.published();
        let g = &p.graph;
        SessionSummary {
            id: self.id.clone(),
            name: self.spec.name.clone(),
            created_at: self.created_at.clone(),
            state: self.state(),
            source: self.spec.source.kind(),
            chunk_size: self.spec.chunk_size,
            stride: self.spec.stride,
            version: p.version,
            objects: g.num_objects(),
            rooms: g.num_rooms(),
            relations: g.num_live_relations(),
            error: self.broken.clone(),
            continues: self.spec.continues.clone(),
            live: self.live.as_ref().map(|live| self.live_progress(live)),
        }
    }

    fn live_progress(&self, live: &Live) -> LiveProgress {
        let (next_seq, kept, dispatched, finished, camera_in_world) = {
            let i = lock(&live.ingest);
            (i.next_seq, i.kept, i.dispatched, i.finished, i.camera_in_world)
        };
        let p = lock(&live.progress);
        LiveProgress {
            frames_received: next_seq,
            frames_kept: kept,
            next_seq,
            chunks_dispatched: dispatched,
            chunks_applied: p.chunks_applied,
            chunks_failed: p.failed_chunks.len() as u64,
            chunks_retrying: p.retrying.len() as u64,
            chunks_pending: dispatched.saturating_sub(p.next_apply),
            chunks_total: finished.then(|| kept.div_ceil(self.spec.chunk_size as u64)),
            finished,
            failures: p.failure_lines(),
            dataset_frames: live.dataset.as_ref().map(|d| d.len()),
            camera_in_world,
        }
    }

    fn broadcast_progress(&self) {
        let _ = self.events.send(Event::Progress(Arc::new(self.summary())));
    }

    /// Runs `f` on the engine (map and query need its structure).
    pub fn with_mapper<T>(&self, f: impl FnOnce(&Mapper) -> T) -> Option<T> {
        self.live.as_ref().map(|live| f(&lock(&live.engine).mapper))
    }

    /// The engine settings (for messages and tests).
    pub fn mapping(&self) -> Option<&MappingConfig> {
        self.live.as_ref().map(|l| &l.mapping)
    }
}

impl Drop for Session {
    fn drop(&mut self) {
        if let Some(live) = self.live.take() {
            self.metrics.sessions.fetch_sub(1, Ordering::Relaxed);
            // The VLM runner owns an async runtime, which must not be dropped on an async thread (the
            // last handle to a session may go there): drop it on a thread of its own.
            let _ = std::thread::Builder::new().name("zing3d-session-drop".into()).spawn(move || drop(live));
        }
    }
}
