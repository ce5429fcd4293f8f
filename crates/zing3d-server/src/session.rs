//! A mapping session: its settings, the frames it was sent, the VLM workers and the engine that applies
//! chunks in order, and the published graph readers see.
//!
//! # The life of a frame
//! 1. `POST .../frames` validates and decodes it ([`crate::frames`]), then [`Session::ingest`] writes its
//!    row (with the image bytes) to the store; the reply comes after that write, so an acknowledged frame
//!    is durable.
//! 2. When the frames the stride keeps fill a chunk (or the session is finished with a partial one), the
//!    chunk index goes to the session's VLM workers (`concurrency` threads, like `build`'s calls in
//!    flight).
//! 3. A worker reads the chunk's frames back from the store (or the dataset), asks the VLM unless the
//!    store already has the answer, and stores the answer before it is applied.
//! 4. Answers are applied in chunk order under the engine lock: the graph's changes, the chunk record,
//!    the new engine snapshot and the release of the chunk's images are one store transaction (one
//!    graph version per chunk, failed chunks included, so every run takes the same path). Then the new
//!    graph is published and the change is broadcast to event subscribers.
//!
//! # Restart
//! `Session::start` on a stored session rebuilds the engine from the latest snapshot, counts the stored frames, and
//! hands every complete chunk not yet applied to the workers again; stored answers are reused, so a
//! killed server continues to the graph an uninterrupted one would have built.

use std::collections::BTreeMap;
use std::path::PathBuf;
use std::sync::atomic::Ordering;
use std::sync::{Arc, Mutex, MutexGuard, RwLock, mpsc};

use serde::{Deserialize, Serialize};
use serde_json::{Value, json};
use tokio::sync::broadcast;
use zing3d_datasets::{Dataset, Frame};
use zing3d_geometry::{PinholeIntrinsics, WorldUp};
use zing3d_graph::{GraphConfig, SaveOptions, SceneGraph};
use zing3d_mapping::{Mapper, MapperState, MappingConfig};
use zing3d_pipeline::ChunkRecord;
use zing3d_store::{FrameRow, Snapshot, Store, VersionCommit};
use zing3d_vlm::{ChunkFrame, ChunkRequest, VlmBackend, VlmRunner};

use crate::changes::{Items, NetChange, net_json, rows_from};
use crate::error::ApiError;
use crate::frames::decode_row;
use crate::metrics::Metrics;
use crate::stored::{StoredGraph, StoredOutcome};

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
    },
    /// A graph file served read-only.
    Graph {
        /// The file.
        path: PathBuf,
    },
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
    /// The state's name.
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
    pub graph_json: String,
    /// Its items by kind and id, for change payloads.
    pub(crate) items: Items,
}

impl Published {
    fn new(version: u64, graph: SceneGraph) -> Result<Self, String> {
        let graph_json = graph
            .to_json_string(&SaveOptions { include_clouds: false, pretty: false })
            .map_err(|e| e.to_string())?;
        let value: Value = serde_json::from_str(&graph_json).map_err(|e| e.to_string())?;
        Ok(Self { version, items: Items::from_graph_json(&value), graph: Arc::new(graph), graph_json })
    }
}

/// An event for subscribers.
#[derive(Debug, Clone)]
pub enum Event {
    /// A new graph version: its number and payload.
    Change(u64, Arc<Value>),
    /// The session's progress changed.
    Progress(Arc<Value>),
}

/// Counters of the frames a session took.
#[derive(Debug, Default)]
struct Ingest {
    /// Frames received (the next `seq`).
    next_seq: u64,
    /// Frames the stride kept.
    kept: u64,
    /// Chunks handed to the workers.
    dispatched: u64,
    /// No more frames come.
    finished: bool,
}

/// A chunk whose outcome is known, waiting for its turn.
struct Ready {
    frames: Vec<Frame>,
    warnings: Vec<String>,
    outcome: StoredOutcome,
}

/// The engine and the order of application.
struct Engine {
    mapper: Mapper,
    /// The next chunk to apply.
    next_apply: u64,
    /// Chunks waiting for earlier ones.
    ready: BTreeMap<u64, Ready>,
    version: u64,
}

/// The change log in memory.
#[derive(Debug, Default)]
struct Log {
    rows: Vec<zing3d_store::ChangeRow>,
    /// (version, chunk) per version, in order.
    versions: Vec<(u64, u64)>,
}

/// What readers of the summary need, apart from the engine so that they never wait for a chunk being
/// applied.
#[derive(Debug, Default)]
struct Progress {
    next_apply: u64,
    chunks_applied: u64,
    chunks_failed: u64,
    failures: Vec<String>,
}

/// What a live session needs besides the published graph.
struct Live {
    store: Arc<Store>,
    /// Started on the first chunk that needs the VLM (a restored, finished session never does).
    runner: std::sync::OnceLock<Result<Arc<VlmRunner>, String>>,
    backend: Arc<dyn VlmBackend>,
    vlm: zing3d_vlm::ResolvedVlmConfig,
    dataset: Option<Arc<Dataset>>,
    mapping: MappingConfig,
    ingest: Mutex<Ingest>,
    engine: Mutex<Engine>,
    progress: Mutex<Progress>,
    /// The change log and each version's chunk, as in the store: readers never wait for a write.
    log: RwLock<Log>,
    jobs: Mutex<Option<mpsc::Sender<u64>>>,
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
}

impl std::fmt::Debug for Session {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Session").field("id", &self.id).field("spec", &self.spec).finish_non_exhaustive()
    }
}

fn lock<T>(m: &Mutex<T>) -> MutexGuard<'_, T> {
    m.lock().unwrap_or_else(std::sync::PoisonError::into_inner)
}

/// Events kept for slow subscribers before they must catch up from the log.
const EVENT_BUFFER: usize = 256;

/// Everything needed to start a live session.
pub(crate) struct LiveParts {
    pub store: Arc<Store>,
    pub backend: Arc<dyn VlmBackend>,
    pub vlm: zing3d_vlm::ResolvedVlmConfig,
    pub mapping: MappingConfig,
    pub metrics: Arc<Metrics>,
}

impl Session {
    /// A graph served read-only.
    pub(crate) fn read_only(
        id: String,
        path: PathBuf,
        graph: SceneGraph,
        metrics: Arc<Metrics>,
    ) -> Result<Self, String> {
        let up = graph.config().world_up.up();
        let spec = SessionSpec {
            name: path.file_name().map_or_else(|| "graph".into(), |n| n.to_string_lossy().into_owned()),
            source: Source::Graph { path },
            chunk_size: 0,
            stride: 1,
            world_up: [up.x, up.y, up.z],
            vlm_model: None,
            concurrency: 1,
            keep_images: false,
            rate_hz: None,
        };
        Ok(Self {
            id,
            created_at: crate::now_rfc3339(),
            spec,
            state: Mutex::new(SessionState::ReadOnly),
            published: RwLock::new(Arc::new(Published::new(0, graph)?)),
            events: broadcast::channel(EVENT_BUFFER).0,
            live: None,
            metrics,
        })
    }

    /// Creates or restores a live session and starts its workers. `row_state` and `finished` come from
    /// the store (a new session: streaming, not finished).
    pub(crate) fn start(
        id: String,
        created_at: String,
        spec: SessionSpec,
        row_state: &str,
        finished: bool,
        parts: LiveParts,
    ) -> Result<Arc<Self>, String> {
        let store = parts.store;
        let up = WorldUp::from_up(spec.world_up.into()).map_err(|e| format!("world_up: {e}"))?;
        let dataset = match &spec.source {
            Source::Dataset { path, stride, start, end, max_frames } => {
                let read = zing3d_datasets::ReadOptions {
                    stride: *stride,
                    start: *start,
                    end: *end,
                    max_frames: *max_frames,
                    ..zing3d_datasets::ReadOptions::default()
                };
                Some(Arc::new(zing3d_datasets::open(path, &read).map_err(|e| e.to_string())?))
            }
            _ => None,
        };
        let mut vlm = parts.vlm;
        vlm.settings.concurrency = spec.concurrency;
        vlm.settings.validate().map_err(|e| e.to_string())?;
        let (mapper, next_apply, version) = match store.snapshot(&id).map_err(|e| e.to_string())? {
            Some(s) => {
                let graph = SceneGraph::from_json_str(&s.graph).map_err(|e| format!("stored graph: {e}"))?;
                let state: MapperState =
                    serde_json::from_str(&s.state).map_err(|e| format!("stored engine state: {e}"))?;
                (
                    Mapper::resume(graph, state, parts.mapping.clone()).map_err(|e| e.to_string())?,
                    s.next_chunk,
                    s.version,
                )
            }
            None => {
                let config = GraphConfig { world_up: up, ..GraphConfig::default() };
                let graph = SceneGraph::new(config).map_err(|e| e.to_string())?;
                (Mapper::new(graph, parts.mapping.clone()).map_err(|e| e.to_string())?, 0, 0)
            }
        };
        let log = Log {
            rows: store.changes_since(&id, 0).map_err(|e| e.to_string())?,
            versions: store
                .versions(&id)
                .map_err(|e| e.to_string())?
                .iter()
                .map(|v| (v.version, v.chunk_index))
                .collect(),
        };
        let (chunks_applied, chunks_failed, failures) = {
            let mut applied = 0u64;
            let mut failed = 0u64;
            let mut failures = Vec::new();
            for v in store.versions(&id).map_err(|e| e.to_string())? {
                match serde_json::from_str::<ChunkRecord>(&v.record).ok().and_then(|r| r.failed) {
                    Some(reason) => {
                        failed += 1;
                        failures.push(format!("chunk {}: {reason}", v.chunk_index));
                    }
                    None => applied += 1,
                }
            }
            (applied, failed, failures)
        };
        let ingest = Ingest {
            next_seq: store.frame_count(&id).map_err(|e| e.to_string())?,
            kept: store.kept_count(&id).map_err(|e| e.to_string())?,
            dispatched: next_apply,
            finished,
        };
        let mut graph = mapper.graph().clone();
        graph.drain_changes();
        let published = Published::new(version, graph)?;
        let state = match SessionState::from_name(row_state) {
            SessionState::Failed => SessionState::Failed,
            _ if finished => SessionState::Finishing,
            _ => SessionState::Streaming,
        };
        let (tx, rx) = mpsc::channel::<u64>();
        let session = Arc::new(Self {
            id,
            created_at,
            spec,
            state: Mutex::new(state),
            published: RwLock::new(Arc::new(published)),
            events: broadcast::channel(EVENT_BUFFER).0,
            live: Some(Live {
                store,
                runner: std::sync::OnceLock::new(),
                backend: parts.backend,
                vlm,
                dataset,
                mapping: parts.mapping,
                ingest: Mutex::new(ingest),
                engine: Mutex::new(Engine { mapper, next_apply, ready: BTreeMap::new(), version }),
                progress: Mutex::new(Progress { next_apply, chunks_applied, chunks_failed, failures }),
                log: RwLock::new(log),
                jobs: Mutex::new(Some(tx)),
            }),
            metrics: parts.metrics,
        });
        session.metrics.sessions.fetch_add(1, Ordering::Relaxed);
        let rx = Arc::new(Mutex::new(rx));
        for w in 0..session.spec.concurrency.max(1) {
            let s = Arc::clone(&session);
            let rx = Arc::clone(&rx);
            std::thread::Builder::new()
                .name(format!("zing3d-session-{w}"))
                .spawn(move || s.worker(&rx))
                .map_err(|e| format!("cannot start a worker: {e}"))?;
        }
        if state == SessionState::Failed {
            // Nothing more is mapped: the workers end.
            if let Some(live) = &session.live {
                lock(&live.jobs).take();
            }
        } else {
            session.dispatch_ready();
            session.finish_if_done();
        }
        if session.dataset().is_some() && !finished && state == SessionState::Streaming {
            let s = Arc::clone(&session);
            std::thread::Builder::new()
                .name("zing3d-dataset-feed".into())
                .spawn(move || s.feed_dataset())
                .map_err(|e| format!("cannot start the dataset reader: {e}"))?;
        }
        Ok(session)
    }

    fn live(&self) -> Result<&Live, ApiError> {
        self.live.as_ref().ok_or_else(|| ApiError::conflict("this session serves a graph read-only"))
    }

    fn dataset(&self) -> Option<&Arc<Dataset>> {
        self.live.as_ref().and_then(|l| l.dataset.as_ref())
    }

    /// The session's state.
    pub fn state(&self) -> SessionState {
        *lock(&self.state)
    }

    fn set_state(&self, state: SessionState) {
        *lock(&self.state) = state;
        if let Some(live) = &self.live {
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
    pub fn summary(&self) -> Value {
        let p = self.published();
        let g = &p.graph;
        let mut v = json!({
            "id": self.id,
            "name": self.spec.name,
            "created_at": self.created_at,
            "state": self.state().name(),
            "source": match &self.spec.source { Source::Frames { .. } => "frames", Source::Dataset { .. } => "dataset", Source::Graph { .. } => "graph" },
            "chunk_size": self.spec.chunk_size,
            "stride": self.spec.stride,
            "version": p.version,
            "objects": g.num_objects(),
            "rooms": g.num_rooms(),
            "relations": g.num_relations(),
        });
        if let Some(live) = &self.live {
            let (next_seq, kept, dispatched, finished) = {
                let i = lock(&live.ingest);
                (i.next_seq, i.kept, i.dispatched, i.finished)
            };
            let (applied, failed, next_apply, failures, dataset_frames) = {
                let p = lock(&live.progress);
                (
                    p.chunks_applied,
                    p.chunks_failed,
                    p.next_apply,
                    p.failures.clone(),
                    live.dataset.as_ref().map(|d| d.len()),
                )
            };
            let total = if finished { Some(kept.div_ceil(self.spec.chunk_size as u64)) } else { None };
            v["frames_received"] = next_seq.into();
            v["frames_kept"] = kept.into();
            v["next_seq"] = next_seq.into();
            v["chunks_dispatched"] = dispatched.into();
            v["chunks_applied"] = applied.into();
            v["chunks_failed"] = failed.into();
            v["chunks_pending"] = dispatched.saturating_sub(next_apply).into();
            v["chunks_total"] = total.map_or(Value::Null, Value::from);
            v["finished"] = finished.into();
            v["failures"] = failures.into();
            v["dataset_frames"] = dataset_frames.map_or(Value::Null, Value::from);
        }
        v
    }

    fn broadcast_progress(&self) {
        let _ = self.events.send(Event::Progress(Arc::new(self.summary())));
    }

    /// Takes one frame: writes its row, then dispatches the chunk it completes. Returns the reply.
    pub(crate) fn ingest(&self, frame: crate::frames::IncomingFrame) -> Result<Value, ApiError> {
        let live = self.live()?;
        if self.state() != SessionState::Streaming {
            return Err(ApiError::conflict(format!(
                "session {} is {}: it takes no more frames",
                self.id,
                self.state().name()
            )));
        }
        if live.dataset.is_some() {
            return Err(ApiError::conflict(
                "this session reads a dataset on the server; it takes no posted frames",
            ));
        }
        let reply = {
            let mut ingest = lock(&live.ingest);
            if ingest.finished {
                return Err(ApiError::conflict(format!(
                    "session {} is finished: it takes no more frames",
                    self.id
                )));
            }
            let seq = ingest.next_seq;
            if let Some(s) = frame.seq {
                if s < seq {
                    // A client retrying a frame whose reply it lost: already durable.
                    return Ok(json!({"seq": s, "duplicate": true, "durable": true}));
                }
                if s > seq {
                    return Err(ApiError::conflict(format!(
                        "frame seq {s} out of order: the session expects {seq}"
                    )));
                }
            }
            let keep = seq % self.spec.stride as u64 == 0;
            let kept_index = keep.then_some(ingest.kept);
            let row = FrameRow {
                session_id: self.id.clone(),
                seq,
                name: frame.name.clone().unwrap_or_else(|| format!("{seq:05}")),
                timestamp_s: frame.timestamp_s,
                world_from_camera: frame.pose_json.clone(),
                kept_index,
                color_format: keep.then(|| frame.color_format.clone()),
                color: keep.then(|| frame.color.clone()),
                depth_format: keep.then(|| frame.depth_format.name()),
                depth: keep.then(|| frame.depth.clone()),
            };
            live.store.insert_frame(&row)?;
            ingest.next_seq += 1;
            if keep {
                ingest.kept += 1;
                self.metrics.frames_kept.fetch_add(1, Ordering::Relaxed);
            }
            self.metrics.frames_received.fetch_add(1, Ordering::Relaxed);
            json!({
                "seq": seq,
                "name": row.name,
                "kept": keep,
                "chunk": kept_index.map(|k| k / self.spec.chunk_size as u64),
                "durable": true,
            })
        };
        self.dispatch_ready();
        self.broadcast_progress();
        Ok(reply)
    }

    /// No more frames: the last partial chunk is mapped too.
    pub(crate) fn finish(&self) -> Result<Value, ApiError> {
        let live = self.live()?;
        {
            let mut ingest = lock(&live.ingest);
            if ingest.finished {
                return Ok(self.summary());
            }
            ingest.finished = true;
        }
        if self.state() == SessionState::Streaming {
            self.set_state(SessionState::Finishing);
        }
        self.dispatch_ready();
        self.finish_if_done();
        Ok(self.summary())
    }

    /// Hands every chunk that is complete (or partial, once finished) to the workers.
    fn dispatch_ready(&self) {
        let Some(live) = &self.live else { return };
        let mut ingest = lock(&live.ingest);
        let size = self.spec.chunk_size as u64;
        loop {
            let c = ingest.dispatched;
            let full = (c + 1) * size <= ingest.kept;
            let partial = ingest.finished && c * size < ingest.kept;
            if !(full || partial) {
                break;
            }
            let sent = lock(&live.jobs).as_ref().is_some_and(|tx| tx.send(c).is_ok());
            if !sent {
                break;
            }
            ingest.dispatched += 1;
            self.metrics.queue_depth.fetch_add(1, Ordering::Relaxed);
        }
    }

    fn finish_if_done(&self) {
        let Some(live) = &self.live else { return };
        let (finished, total) = {
            let i = lock(&live.ingest);
            (i.finished, i.kept.div_ceil(self.spec.chunk_size as u64))
        };
        let applied_all = lock(&live.progress).next_apply >= total;
        if finished
            && applied_all
            && matches!(self.state(), SessionState::Streaming | SessionState::Finishing)
        {
            self.set_state(SessionState::Done);
            // No more chunks: the workers end.
            lock(&live.jobs).take();
        }
    }

    /// A VLM worker: takes chunk indices until the session ends.
    fn worker(self: &Arc<Self>, rx: &Mutex<mpsc::Receiver<u64>>) {
        loop {
            let next = lock(rx).recv();
            let Ok(ci) = next else { return };
            if self.state() == SessionState::Failed {
                continue;
            }
            let ready = self.prepare_chunk(ci);
            self.deliver(ci, ready);
        }
    }

    /// Reads a chunk's frames and gets its outcome: the stored answer, or a VLM call whose answer is
    /// stored before it is applied.
    fn prepare_chunk(&self, ci: u64) -> Ready {
        let Some(live) = &self.live else {
            return Ready { frames: Vec::new(), warnings: Vec::new(), outcome: failed_outcome("no engine") };
        };
        let size = self.spec.chunk_size as u64;
        let (frames, warnings) = match self.load_frames(live, ci * size..(ci + 1) * size) {
            Ok(f) => f,
            Err(e) => return Ready { frames: Vec::new(), warnings: Vec::new(), outcome: failed_outcome(&e) },
        };
        let stored = live
            .store
            .answers_from(&self.id, ci)
            .ok()
            .and_then(|a| a.into_iter().find(|(c, _)| *c == ci))
            .and_then(|(_, text)| serde_json::from_str::<StoredOutcome>(&text).ok());
        if let Some(outcome) = stored {
            return Ready { frames, warnings, outcome };
        }
        if frames.is_empty() {
            return Ready {
                frames,
                warnings,
                outcome: failed_outcome("no frame of the chunk could be read"),
            };
        }
        let request = ChunkRequest {
            chunk_index: usize::try_from(ci).unwrap_or(usize::MAX),
            frames: frames
                .iter()
                .map(|f| ChunkFrame { name: f.name.clone(), image: Arc::new(f.color.clone()) })
                .collect(),
        };
        let runner = match live.runner.get_or_init(|| {
            VlmRunner::with_backend(Arc::clone(&live.backend), &live.vlm)
                .map(Arc::new)
                .map_err(|e| e.to_string())
        }) {
            Ok(r) => Arc::clone(r),
            Err(e) => {
                return Ready {
                    frames,
                    warnings,
                    outcome: failed_outcome(&format!("the VLM cannot start: {e}")),
                };
            }
        };
        let mut outcome = failed_outcome("the VLM runner gave no outcome");
        let report = runner.run(std::iter::once(request), |o| {
            outcome = match &o.result {
                Ok(g) => match StoredGraph::from_graph(g) {
                    Ok(sg) => StoredOutcome { graph: Some(sg), failed: None, calls: o.calls.clone() },
                    Err(e) => StoredOutcome { graph: None, failed: Some(e), calls: o.calls.clone() },
                },
                Err(f) => {
                    StoredOutcome { graph: None, failed: Some(f.reason.clone()), calls: o.calls.clone() }
                }
            };
        });
        for c in &report.calls {
            self.metrics.record_call(c.latency_ms / 1000.0);
        }
        // Only answers are stored: a failed call is tried again after a restart.
        let encoded = if outcome.graph.is_some() { Some(serde_json::to_string(&outcome)) } else { None };
        match encoded {
            None => {}
            Some(Ok(text)) => {
                if let Err(e) = live.store.put_answer(&self.id, ci, &text) {
                    tracing::error!(session = %self.id, chunk = ci, "cannot store the answer: {e}");
                }
            }
            Some(Err(e)) => tracing::error!(session = %self.id, chunk = ci, "cannot encode the answer: {e}"),
        }
        Ready { frames, warnings, outcome }
    }

    /// Decodes the kept frames of `range`: from the store's bytes, or from the dataset.
    fn load_frames(
        &self,
        live: &Live,
        range: std::ops::Range<u64>,
    ) -> Result<(Vec<Frame>, Vec<String>), String> {
        let rows = live.store.kept_frames(&self.id, range).map_err(|e| e.to_string())?;
        let mut frames = Vec::with_capacity(rows.len());
        let mut warnings = Vec::new();
        for row in rows {
            let kept = row.kept_index.unwrap_or(0);
            let loaded = match (&live.dataset, &self.spec.source) {
                (Some(d), _) => {
                    d.load(usize::try_from(kept).unwrap_or(usize::MAX)).map_err(|e| e.to_string())
                }
                (None, Source::Frames { intrinsics, depth_units_per_metre }) => {
                    decode_row(&row, &self.id, intrinsics, *depth_units_per_metre)
                }
                _ => Err("no frame source".into()),
            };
            match loaded {
                Ok(mut f) => {
                    f.index = usize::try_from(kept).unwrap_or(usize::MAX);
                    frames.push(f);
                }
                Err(e) => warnings.push(format!("frame {} ({}) skipped: {e}", row.seq, row.name)),
            }
        }
        Ok((frames, warnings))
    }

    /// Applies ready chunks in order.
    fn deliver(&self, ci: u64, ready: Ready) {
        let Some(live) = &self.live else { return };
        let mut engine = lock(&live.engine);
        engine.ready.insert(ci, ready);
        loop {
            let next = engine.next_apply;
            let Some(r) = engine.ready.remove(&next) else { break };
            self.metrics.queue_depth.fetch_sub(1, Ordering::Relaxed);
            if let Err(e) = self.apply(live, &mut engine, next, r) {
                tracing::error!(session = %self.id, chunk = next, "the session stopped: {e}");
                lock(&live.progress).failures.push(format!("chunk {next}: {e}"));
                engine.ready.clear();
                drop(engine);
                self.set_state(SessionState::Failed);
                lock(&live.jobs).take();
                return;
            }
        }
        drop(engine);
        self.finish_if_done();
    }

    fn apply(&self, live: &Live, engine: &mut Engine, ci: u64, ready: Ready) -> Result<(), String> {
        let Ready { frames, mut warnings, outcome } = ready;
        let mut record = ChunkRecord {
            chunk_index: usize::try_from(ci).unwrap_or(usize::MAX),
            frames: frames.iter().map(|f| f.name.clone()).collect(),
            load_s: 0.0,
            vlm_s: outcome.calls.iter().map(|c| c.latency_ms).sum::<f64>() / 1000.0,
            vlm_calls: outcome.calls.len(),
            failed: outcome.failed.clone(),
            mapping: None,
            warnings: Vec::new(),
        };
        if let Some(stored) = &outcome.graph {
            match zing3d_pipeline::apply_chunk_answer(&mut engine.mapper, &stored.to_graph()?, &frames) {
                Ok(Ok((report, w))) => {
                    warnings.extend(w);
                    record.mapping = Some(report);
                }
                Ok(Err(reason)) => record.failed = Some(reason),
                Err(e) => return Err(e.to_string()),
            }
        }
        record.warnings = warnings;
        let changes = engine.mapper.graph_mut().drain_changes();
        let rows = rows_from(&changes);
        let version = engine.version + 1;
        let graph_text = engine
            .mapper
            .graph()
            .to_json_string(&SaveOptions { include_clouds: true, pretty: false })
            .map_err(|e| e.to_string())?;
        let state_text = serde_json::to_string(engine.mapper.state()).map_err(|e| e.to_string())?;
        let record_text = serde_json::to_string(&record).map_err(|e| e.to_string())?;
        let snapshot = Snapshot { version, next_chunk: ci + 1, graph: graph_text, state: state_text };
        let size = self.spec.chunk_size as u64;
        live.store
            .commit_version(&VersionCommit {
                session_id: &self.id,
                version,
                chunk_index: ci,
                kept_frames: ci * size..(ci + 1) * size,
                keep_images: self.spec.keep_images,
                record: &record_text,
                changes: &rows,
                snapshot: &snapshot,
            })
            .map_err(|e| e.to_string())?;
        engine.version = version;
        engine.next_apply = ci + 1;
        {
            let mut log = live.log.write().unwrap_or_else(std::sync::PoisonError::into_inner);
            log.rows.extend(rows.iter().cloned().map(|mut r| {
                r.version = version;
                r
            }));
            log.versions.push((version, ci));
        }
        {
            let mut p = lock(&live.progress);
            p.next_apply = ci + 1;
            match &record.failed {
                Some(reason) => {
                    p.chunks_failed += 1;
                    p.failures.push(format!("chunk {ci}: {reason}"));
                    self.metrics.chunks_failed.fetch_add(1, Ordering::Relaxed);
                    tracing::warn!(session = %self.id, chunk = ci, "chunk failed: {reason}");
                }
                None => {
                    p.chunks_applied += 1;
                    self.metrics.chunks_applied.fetch_add(1, Ordering::Relaxed);
                }
            }
        }
        let published = Arc::new(Published::new(version, engine.mapper.graph().clone())?);
        *self.published.write().unwrap_or_else(std::sync::PoisonError::into_inner) = Arc::clone(&published);
        let net = NetChange::compose(&rows);
        let mut payload = net_json(&net, &published.items);
        payload["version"] = version.into();
        payload["chunk"] = ci.into();
        payload["failed"] = record.failed.clone().map_or(Value::Null, Value::from);
        let _ = self.events.send(Event::Change(version, Arc::new(payload)));
        Ok(())
    }

    /// The change since `since` (a version), with the items as they are now.
    pub fn changes_since(&self, since: u64) -> Result<Value, ApiError> {
        let p = self.published();
        if since > p.version {
            return Err(ApiError::bad_request(format!(
                "since={since} is after the current version {}",
                p.version
            )));
        }
        let net = match &self.live {
            Some(live) => {
                let log = live.log.read().unwrap_or_else(std::sync::PoisonError::into_inner);
                NetChange::compose(log.rows.iter().filter(|r| r.version > since && r.version <= p.version))
            }
            None => NetChange::default(),
        };
        let mut v = net_json(&net, &p.items);
        v["since"] = since.into();
        v["version"] = p.version.into();
        Ok(v)
    }

    /// One event payload per version in `(since, upto]`, from the log, with the items as they are now
    /// (for a subscriber that connected late or fell behind).
    pub fn change_events(&self, since: u64, upto: u64) -> Result<Vec<(u64, Value)>, ApiError> {
        let Some(live) = &self.live else { return Ok(Vec::new()) };
        let p = self.published();
        let log = live.log.read().unwrap_or_else(std::sync::PoisonError::into_inner);
        let mut out = Vec::new();
        for &(version, chunk) in log.versions.iter().filter(|(v, _)| *v > since && *v <= upto) {
            let mine = log.rows.iter().filter(|r| r.version == version);
            let mut payload = net_json(&NetChange::compose(mine), &p.items);
            payload["version"] = version.into();
            payload["chunk"] = chunk.into();
            payload["replayed"] = true.into();
            out.push((version, payload));
        }
        Ok(out)
    }

    /// Runs `f` on the engine (map and query need its structure).
    pub fn with_mapper<T>(&self, f: impl FnOnce(&Mapper) -> T) -> Option<T> {
        self.live.as_ref().map(|live| f(&lock(&live.engine).mapper))
    }

    /// Reads a dataset session's frames into the store, paced by `rate_hz`, then finishes it.
    fn feed_dataset(self: Arc<Self>) {
        let Some(live) = &self.live else { return };
        let Some(dataset) = live.dataset.clone() else { return };
        let period =
            self.spec.rate_hz.filter(|r| *r > 0.0).map(|r| std::time::Duration::from_secs_f64(1.0 / r));
        let start = lock(&live.ingest).next_seq;
        for i in usize::try_from(start).unwrap_or(usize::MAX)..dataset.len() {
            if self.state() != SessionState::Streaming {
                return;
            }
            let t = std::time::Instant::now();
            let e = &dataset.entries()[i];
            let pose = e.pose.as_ref().map(|p| p.to_homogeneous()).ok();
            let pose_json = pose.map_or_else(
                || "null".into(),
                |m| {
                    let rows: Vec<Vec<f64>> = (0..4).map(|r| (0..4).map(|c| m[(r, c)]).collect()).collect();
                    serde_json::to_string(&rows).unwrap_or_default()
                },
            );
            let row = FrameRow {
                session_id: self.id.clone(),
                seq: i as u64,
                name: e.name.clone(),
                timestamp_s: e.timestamp_s,
                world_from_camera: pose_json,
                kept_index: Some(i as u64),
                ..FrameRow::default()
            };
            {
                let mut ingest = lock(&live.ingest);
                if let Err(err) = live.store.insert_frame(&row) {
                    tracing::error!(session = %self.id, "cannot record a dataset frame: {err}");
                    return;
                }
                ingest.next_seq += 1;
                ingest.kept += 1;
            }
            self.metrics.frames_received.fetch_add(1, Ordering::Relaxed);
            self.metrics.frames_kept.fetch_add(1, Ordering::Relaxed);
            self.dispatch_ready();
            self.broadcast_progress();
            if let Some(p) = period {
                std::thread::sleep(p.saturating_sub(t.elapsed()));
            }
        }
        if let Err(e) = self.finish() {
            tracing::error!(session = %self.id, "cannot finish: {e}");
        }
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

fn failed_outcome(reason: &str) -> StoredOutcome {
    StoredOutcome { graph: None, failed: Some(reason.into()), calls: Vec::new() }
}
