//! Starting a session: a graph served read-only, a new live session, or a stored one restored from its
//! snapshot, log and frame rows; then its VLM workers (and, for a dataset, its reader) start.

use std::collections::BTreeMap;
use std::path::PathBuf;
use std::sync::atomic::Ordering;
use std::sync::{Arc, Mutex, RwLock};

use tokio::sync::broadcast;
use zing3d_geometry::WorldUp;
use zing3d_graph::SceneGraph;
use zing3d_mapping::{Mapper, MapperState};
use zing3d_pipeline::ChunkRecord;
use zing3d_store::Store;

use super::apply::{Engine, Log, Progress};
use super::ingest::{Ingest, camera_position};
use super::{Live, LiveParts, Published, Session, SessionSpec, SessionState, Source};
use crate::error::{Result, ServerError};
use crate::metrics::Metrics;

impl Session {
    /// A graph served read-only.
    pub(crate) fn read_only(
        id: String,
        path: PathBuf,
        graph: SceneGraph,
        metrics: Arc<Metrics>,
        event_buffer: usize,
    ) -> Result<Self> {
        let name = path.file_name().map_or_else(|| "graph".into(), |n| n.to_string_lossy().into_owned());
        let spec = spec_without_engine(name, Source::Graph { path }, &graph);
        let at = crate::now_rfc3339();
        Self::without_engine(id, at, spec, SessionState::ReadOnly, graph, metrics, event_buffer)
    }

    /// A stored session that could not be restored: failed with `reason`, serving the graph of its
    /// last snapshot when that still reads (`graph`), mapping nothing. The store is left as it is, so
    /// a restart after its cause is fixed (a dataset put back, a key given) restores it.
    pub(crate) fn broken(
        id: String,
        created_at: String,
        spec: Option<SessionSpec>,
        graph: SceneGraph,
        reason: String,
        metrics: Arc<Metrics>,
        event_buffer: usize,
    ) -> Result<Self> {
        let spec = spec.unwrap_or_else(|| spec_without_engine(id.clone(), Source::Unreadable, &graph));
        let mut session =
            Self::without_engine(id, created_at, spec, SessionState::Failed, graph, metrics, event_buffer)?;
        session.broken = Some(reason);
        Ok(session)
    }

    /// A session that serves `graph` and maps nothing.
    fn without_engine(
        id: String,
        created_at: String,
        spec: SessionSpec,
        state: SessionState,
        graph: SceneGraph,
        metrics: Arc<Metrics>,
        event_buffer: usize,
    ) -> Result<Self> {
        Ok(Self {
            id,
            created_at,
            spec,
            state: Mutex::new(state),
            published: RwLock::new(Arc::new(Published::new(0, graph)?)),
            events: broadcast::channel(event_buffer).0,
            live: None,
            metrics,
            broken: None,
            deleted: std::sync::atomic::AtomicBool::new(false),
            stopping: std::sync::atomic::AtomicBool::new(false),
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
    ) -> Result<Arc<Self>> {
        let store = parts.store;
        let up = WorldUp::from_up(spec.world_up.into()).map_err(ServerError::WorldUp)?;
        let dataset = match &spec.source {
            Source::Dataset { path, stride, start, end, max_frames, bag } => {
                let read = zing3d_datasets::ReadOptions {
                    stride: *stride,
                    start: *start,
                    end: *end,
                    max_frames: *max_frames,
                    confine_to: parts.datasets_root.clone(),
                    bag: bag.clone(),
                    ..zing3d_datasets::ReadOptions::default()
                };
                match zing3d_datasets::open(path, &read) {
                    Ok(d) => Some(Arc::new(d)),
                    // A session that is done reads no more frames: it serves its graph without them.
                    Err(e) if row_state == SessionState::Done.name() => {
                        tracing::warn!(
                            session = %id,
                            "its dataset does not open ({e}): the finished graph is served without it"
                        );
                        None
                    }
                    Err(e) => return Err(e.into()),
                }
            }
            _ => None,
        };
        let mut vlm = parts.vlm;
        vlm.settings.concurrency = spec.concurrency;
        vlm.settings.validate()?;
        let engine = restore_engine(&store, &id, spec.continues.as_deref(), up, &parts.mapping)?;
        let (log, progress) = restore_log(&store, &id, engine.next_apply)?;
        let ingest = Ingest {
            next_seq: store.frame_count(&id)?,
            kept: store.kept_count(&id)?,
            dispatched: engine.next_apply,
            finished,
            camera_in_world: store.last_pose(&id)?.as_deref().and_then(camera_position),
        };
        let mut graph = engine.mapper.graph().clone();
        graph.drain_changes();
        let published = Published::new(engine.version, graph)?;
        let state = match SessionState::from_name(row_state) {
            SessionState::Failed => SessionState::Failed,
            _ if finished => SessionState::Finishing,
            _ => SessionState::Streaming,
        };
        let session = Arc::new(Self {
            id,
            created_at,
            spec,
            state: Mutex::new(state),
            published: RwLock::new(Arc::new(published)),
            events: broadcast::channel(parts.limits.event_buffer).0,
            live: Some(Live {
                store,
                runner: std::sync::OnceLock::new(),
                backend: parts.backend,
                vlm,
                dataset,
                mapping: parts.mapping,
                image_limits: parts.limits.image,
                ingest: Mutex::new(ingest),
                engine: Mutex::new(engine),
                progress: Mutex::new(progress),
                log: RwLock::new(log),
                jobs: Mutex::new(None),
            }),
            metrics: parts.metrics,
            broken: None,
            deleted: std::sync::atomic::AtomicBool::new(false),
            stopping: std::sync::atomic::AtomicBool::new(false),
        });
        session.metrics.sessions.fetch_add(1, Ordering::Relaxed);
        session.start_threads(state, finished)?;
        Ok(session)
    }

    /// Starts the VLM workers, hands them the chunks that are due and the failed chunks to try again,
    /// and starts a dataset's reader.
    fn start_threads(self: &Arc<Self>, state: SessionState, finished: bool) -> Result<()> {
        // Nothing more is mapped in a session that stopped: it gets no workers.
        if state != SessionState::Failed
            && let Some(live) = &self.live
        {
            self.spawn_workers(live)?;
            if let Err(e) = self.retry_failed() {
                tracing::warn!(session = %self.id, "its failed chunks are not tried again: {e}");
            }
            self.dispatch_ready();
            self.finish_if_done();
        }
        if self.dataset().is_some() && !finished && state == SessionState::Streaming {
            let s = Arc::clone(self);
            std::thread::Builder::new()
                .name("zing3d-dataset-feed".into())
                .spawn(move || s.feed_dataset())
                .map_err(|source| ServerError::Thread { what: "the dataset reader", source })?;
        }
        Ok(())
    }
}

/// The settings of a session that maps nothing: its name, its source, the graph's up axis.
fn spec_without_engine(name: String, source: Source, graph: &SceneGraph) -> SessionSpec {
    let up = graph.config().world_up.up();
    SessionSpec {
        name,
        source,
        chunk_size: 0,
        stride: 1,
        world_up: [up.x, up.y, up.z],
        vlm_model: None,
        concurrency: 1,
        keep_images: false,
        rate_hz: None,
        continues: None,
        frames_per_call: None,
    }
}

/// The engine from the session's latest snapshot; before its first, from the latest snapshot of the
/// session it continues (as that graph's next visit), else a new one on an empty graph.
fn restore_engine(
    store: &Store,
    id: &str,
    continues: Option<&str>,
    up: WorldUp,
    mapping: &zing3d_mapping::MappingConfig,
) -> Result<Engine> {
    let resume = |s: &zing3d_store::Snapshot| -> Result<Mapper> {
        let graph = SceneGraph::from_json_str(&s.graph).map_err(ServerError::graph("stored graph"))?;
        let state: MapperState =
            serde_json::from_str(&s.state).map_err(ServerError::json("stored engine state"))?;
        Ok(Mapper::resume(graph, state, mapping.clone())?)
    };
    let earlier = match (store.snapshot(id)?, continues) {
        (None, Some(other)) => {
            let s = store.snapshot(other)?;
            if s.is_none() {
                tracing::warn!(session = %id, "the session it continues ({other}) has no graph: it starts empty");
            }
            s
        }
        _ => None,
    };
    let (mapper, next_apply, version) = match (store.snapshot(id)?, earlier) {
        (Some(s), _) => (resume(&s)?, s.next_chunk, s.version),
        (None, Some(s)) => {
            let mut mapper = resume(&s)?;
            mapper.next_visit();
            (mapper, 0, 0)
        }
        (None, None) => {
            let config = mapping.graph_config(up);
            let graph = SceneGraph::new(config).map_err(ServerError::graph("a new graph"))?;
            (Mapper::new(graph, mapping.clone())?, 0, 0)
        }
    };
    Ok(Engine { mapper, next_apply, ready: BTreeMap::new(), version })
}

/// The change log and the chunk counts from the session's stored versions.
fn restore_log(store: &Store, id: &str, next_apply: u64) -> Result<(Log, Progress)> {
    let versions = store.versions(id)?;
    let mut progress = Progress { next_apply, ..Progress::default() };
    // A chunk's latest version says how it ended: a retried chunk failed first, then was applied.
    for v in &versions {
        match serde_json::from_str::<ChunkRecord>(&v.record).ok().and_then(|r| r.failed) {
            Some(reason) => {
                progress.failed_chunks.insert(v.chunk_index, reason);
            }
            None => {
                progress.failed_chunks.remove(&v.chunk_index);
                progress.chunks_applied += 1;
            }
        }
    }
    let log = Log {
        rows: store.changes_since(id, 0)?,
        versions: versions.iter().map(|v| (v.version, v.chunk_index)).collect(),
    };
    Ok((log, progress))
}
