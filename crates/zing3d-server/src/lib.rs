//! `zing3d serve`: a live mapping service. Robots post posed RGB-D frames; planners and people read the
//! graph as it grows, over HTTP and Server-Sent Events; everything acknowledged is in a SQLite store and
//! survives a `kill -9`.
//!
//! # Concepts
//! - **Sessions.** A session is one mapping run: frames posted by a client (with the camera given once),
//!   a dataset on the server's disk (inside `--datasets`), or a graph file served read-only (`--graph`).
//!   Frames are chunked as `zing3d build` chunks them (stride, chunk size), chunks go to the VLM with
//!   several calls in flight, and answers are applied in chunk order ([`session`]).
//! - **Versions and changes.** Every chunk makes one graph version. The store keeps the change log; a
//!   client asks for the net change since the version it has (`GET .../changes?since=V`) or subscribes
//!   to the changes as they happen (`GET .../events`).
//! - **Durability.** A frame is acknowledged after its row is committed (WAL, `synchronous = FULL`); a
//!   chunk's answer is stored before it is applied; a version commits its changes and the engine
//!   snapshot in one transaction. A restarted server resumes every unfinished session to the graph an
//!   uninterrupted one would have built.
//! - **Safe by default.** Loopback bind; a non-loopback bind needs a token; bearer-token auth on the API
//!   and metrics; body-size, image-size and per-client rate limits; every field validated, with JSON
//!   errors and 4xx codes; no CORS unless an origin is named. See `docs/serve.md`.
//!
//! # Implementation
//! `accept` holds the accept loop (connection cap, header timeout, graceful shutdown), [`api`] the
//! routes and handlers, [`body`] the JSON bodies they answer, `guard` the middleware (auth, rate
//! limit, body deadline and budget, CORS, JSON errors, metrics), [`frames`] the multipart frame,
//! [`session`] the sessions (restore, ingest, VLM workers, applying chunks), `changes` the change
//! log's composition, `stored` the stored answer, and [`metrics`] the Prometheus counters. Handlers
//! never block the async threads: store writes, summaries, decoding and mapping run on blocking
//! threads, and each session's VLM calls on its own worker threads.
#![deny(missing_docs)]

mod accept;
pub mod api;
pub mod body;
mod changes;
mod error;
mod events;
pub mod frames;
mod guard;
pub mod metrics;
mod request;
pub mod session;
mod stored;

use std::collections::BTreeMap;
use std::net::{IpAddr, Ipv4Addr, SocketAddr};
use std::path::{Path, PathBuf};
use std::sync::{Arc, RwLock};

use zing3d_datasets::ImageLimits;
use zing3d_mapping::MappingConfig;
use zing3d_store::Store;
use zing3d_vlm::{ResolvedVlmConfig, VlmBackend};

pub use error::{ApiError, BackendError, Result, ServerError};
pub use session::{Session, SessionSpec, SessionState, Source};

/// The id of the session that serves `--graph`.
pub const READ_ONLY_SESSION: &str = "graph";

/// What a backend is built for: a session's dataset (the simulated VLM answers from its truth) and
/// the model the session asked for.
#[derive(Debug, Clone, Copy)]
pub struct BackendRequest<'a> {
    /// The session's dataset on the server's disk, if it reads one.
    pub dataset: Option<&'a Path>,
    /// The model the session chose, if it chose one.
    pub model: Option<&'a str>,
}

/// Builds a session's VLM backend (the CLI adds the simulated VLM this way).
pub type BackendFactory =
    Arc<dyn Fn(&BackendRequest<'_>) -> std::result::Result<Arc<dyn VlmBackend>, BackendError> + Send + Sync>;

/// The service's limits: every bound on what a client may send or make the service hold.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ServiceLimits {
    /// Largest frame request (multipart body), bytes.
    pub max_frame_bytes: usize,
    /// Largest JSON request body, bytes.
    pub max_json_bytes: usize,
    /// Image sizes accepted.
    pub image: ImageLimits,
    /// Requests per second one client (IP address) may make, sustained.
    pub rate_per_s: f64,
    /// Requests one client may make in a burst.
    pub rate_burst: f64,
    /// Clients the rate limit tracks before it forgets the idle ones.
    pub max_tracked_clients: usize,
    /// Most sessions a store may hold.
    pub max_sessions: usize,
    /// Largest chunk a session may ask for.
    pub max_chunk_size: usize,
    /// Largest stride a session may ask for.
    pub max_stride: usize,
    /// Most VLM calls in flight a session may ask for.
    pub max_concurrency: usize,
    /// Longest session name, characters.
    pub max_session_name_chars: usize,
    /// Longest VLM model name a session may choose, bytes.
    pub max_model_name_bytes: usize,
    /// Fastest pace a dataset session may be read at, frames per second.
    pub max_rate_hz: f64,
    /// Longest dataset path (relative to `--datasets`), bytes.
    pub max_dataset_path_bytes: usize,
    /// Most fields of a multipart frame.
    pub max_frame_fields: usize,
    /// Longest frame name, characters.
    pub max_frame_name_chars: usize,
    /// Longest session id looked up, bytes (longer ones are no session).
    pub max_session_id_bytes: usize,
    /// Longest navigation query, characters.
    pub max_query_chars: usize,
    /// Most objects a query may keep besides the goal.
    pub max_query_objects: usize,
    /// Largest robot radius a query may give, metres.
    pub max_robot_radius_m: f64,
    /// Events a session keeps for slow subscribers before they must catch up from the log.
    pub event_buffer: usize,
    /// Most bytes of a non-JSON error body (axum's rejections) read to turn it into a JSON error.
    pub max_rejection_text_bytes: usize,
    /// Connections open at once; further clients wait in the listen queue (no descriptor is spent on
    /// them) until one closes.
    pub max_connections: usize,
    /// Longest wait for a request's headers (also an idle keep-alive connection's next request),
    /// seconds: a client that trickles its headers is cut off.
    pub header_read_timeout_s: f64,
    /// Longest wait for a request's whole body, seconds: a client that trickles its upload gets 408.
    pub body_read_timeout_s: f64,
    /// Most request-body bytes held at once across all requests (uploads beyond it get 503 with
    /// `Retry-After`).
    pub max_body_bytes_in_flight: usize,
    /// Event-stream subscribers at once (more get 503).
    pub max_event_clients: usize,
    /// Queries with `vlm: true` in flight at once, each on a thread of its own (more get 503).
    pub max_vlm_queries: usize,
}

impl Default for ServiceLimits {
    fn default() -> Self {
        Self {
            max_frame_bytes: 64 << 20,
            max_json_bytes: 1 << 20,
            image: ImageLimits::default(),
            rate_per_s: 100.0,
            rate_burst: 200.0,
            max_tracked_clients: 10_000,
            max_sessions: 256,
            max_chunk_size: 100,
            max_stride: 10_000,
            max_concurrency: 16,
            max_session_name_chars: 128,
            max_model_name_bytes: 200,
            max_rate_hz: 1000.0,
            max_dataset_path_bytes: 1024,
            max_frame_fields: 16,
            max_frame_name_chars: 128,
            max_session_id_bytes: 64,
            max_query_chars: 500,
            max_query_objects: 50,
            max_robot_radius_m: 5.0,
            event_buffer: 256,
            max_rejection_text_bytes: 4096,
            max_connections: 512,
            header_read_timeout_s: 10.0,
            body_read_timeout_s: 60.0,
            max_body_bytes_in_flight: 256 << 20,
            max_event_clients: 256,
            max_vlm_queries: 4,
        }
    }
}

/// Shortest bearer token accepted, characters.
pub const MIN_TOKEN_CHARS: usize = 16;

/// Default port.
pub const DEFAULT_PORT: u16 = 8080;

/// The service's settings.
#[derive(Clone)]
pub struct ServerConfig {
    /// Address to bind (loopback by default).
    pub bind: IpAddr,
    /// Port (0: any free port).
    pub port: u16,
    /// Bearer token the API requires; needed for a non-loopback bind.
    pub token: Option<String>,
    /// The store's folder.
    pub store_dir: PathBuf,
    /// Serve this graph read-only instead of mapping.
    pub graph: Option<PathBuf>,
    /// The VLM settings sessions use.
    pub vlm: ResolvedVlmConfig,
    /// Builds a session's backend; default: the backend `vlm` names.
    pub backends: Option<BackendFactory>,
    /// The engine's settings.
    pub mapping: MappingConfig,
    /// Datasets on the server's disk that sessions may map (none: dataset sessions are refused).
    pub datasets_root: Option<PathBuf>,
    /// Limits.
    pub limits: ServiceLimits,
    /// The one origin allowed to call the API from a browser page of another origin (none: no CORS).
    pub cors_origin: Option<String>,
    /// Host names (the `Host` header's, without the port) served besides loopback ones and the bound
    /// address, when the server has no token (see `docs/serve.md`, DNS rebinding).
    pub allowed_hosts: Vec<String>,
}

impl std::fmt::Debug for ServerConfig {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("ServerConfig")
            .field("bind", &self.bind)
            .field("port", &self.port)
            .field("token", &self.token.as_ref().map(|_| "***"))
            .field("store_dir", &self.store_dir)
            .field("graph", &self.graph)
            .field("vlm", &self.vlm)
            .field("datasets_root", &self.datasets_root)
            .field("limits", &self.limits)
            .field("cors_origin", &self.cors_origin)
            .field("allowed_hosts", &self.allowed_hosts)
            .finish_non_exhaustive()
    }
}

impl ServerConfig {
    /// Settings with defaults: loopback, [`DEFAULT_PORT`], no token, the store in `./zing3d-store`.
    #[must_use]
    pub fn new(vlm: ResolvedVlmConfig) -> Self {
        Self {
            bind: IpAddr::V4(Ipv4Addr::LOCALHOST),
            port: DEFAULT_PORT,
            token: None,
            store_dir: PathBuf::from("zing3d-store"),
            graph: None,
            vlm,
            backends: None,
            mapping: MappingConfig::default(),
            datasets_root: None,
            limits: ServiceLimits::default(),
            cors_origin: None,
            allowed_hosts: Vec::new(),
        }
    }

    /// Checks the settings.
    ///
    /// # Errors
    /// [`ServerError::Config`]: a non-loopback bind without a token, an empty token, zero limits.
    pub fn validate(&self) -> Result<()> {
        if let Some(t) = &self.token
            && (t.len() < MIN_TOKEN_CHARS || t.chars().any(|c| c.is_whitespace() || c.is_control()))
        {
            return Err(ServerError::Config(format!(
                "the token must be at least {MIN_TOKEN_CHARS} characters without spaces \
                 (e.g. `openssl rand -hex 32`)"
            )));
        }
        if !self.bind.is_loopback() && self.token.is_none() {
            return Err(ServerError::Config(format!(
                "binding {} exposes the service beyond this machine: give a token (--token or ZING3D_TOKEN)",
                self.bind
            )));
        }
        let l = &self.limits;
        let counts = [
            l.max_frame_bytes,
            l.max_json_bytes,
            l.max_chunk_size,
            l.max_concurrency,
            l.max_tracked_clients,
            l.max_stride,
            l.max_frame_fields,
            l.event_buffer,
            l.max_connections,
            l.max_event_clients,
            l.max_vlm_queries,
        ];
        if counts.contains(&0) {
            return Err(ServerError::Config(
                "body, chunk, stride, concurrency, field, client, connection, event and query limits must be \
                 at least 1"
                    .into(),
            ));
        }
        let timeouts = [l.header_read_timeout_s, l.body_read_timeout_s];
        if timeouts.iter().any(|t| !(t.is_finite() && *t > 0.0 && *t <= 3600.0)) {
            return Err(ServerError::Config("read timeouts must be above 0 and at most 3600 s".into()));
        }
        if l.max_body_bytes_in_flight < l.max_frame_bytes.max(l.max_json_bytes) {
            return Err(ServerError::Config(
                "the request bytes held at once (--max-upload-mb) must hold one request of the largest size \
                 (--max-frame-mb)"
                    .into(),
            ));
        }
        if !(l.rate_per_s > 0.0 && l.rate_burst >= 1.0) {
            return Err(ServerError::Config(
                "the rate limit must be positive with a burst of at least 1".into(),
            ));
        }
        if let Some(o) = &self.cors_origin
            && !(o.starts_with("http://") || o.starts_with("https://"))
        {
            return Err(ServerError::Config(format!("--cors-origin {o:?} must be an http(s) origin")));
        }
        Ok(())
    }
}

/// The running service's state, shared by the handlers.
pub struct Service {
    config: ServerConfig,
    store: Option<Arc<Store>>,
    sessions: RwLock<BTreeMap<String, Arc<Session>>>,
    /// Creation order of the sessions (the list's order).
    order: RwLock<Vec<String>>,
    metrics: Arc<metrics::Metrics>,
    limiter: guard::RateLimiter,
    /// Request-body bytes that may be held at once, in KiB permits.
    pub(crate) body_budget: Arc<tokio::sync::Semaphore>,
    /// Queries with a VLM call in flight.
    pub(crate) vlm_queries: Arc<tokio::sync::Semaphore>,
    /// The maps beside a read-only graph, one per storey.
    read_only_maps: Vec<zing3d_query::OccupancyMap>,
}

impl std::fmt::Debug for Service {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Service").field("config", &self.config).finish_non_exhaustive()
    }
}

/// Now, RFC 3339 UTC with milliseconds (`2026-12-17T10:00:00.123Z`).
#[must_use]
pub fn now_rfc3339() -> String {
    humantime::format_rfc3339_millis(std::time::SystemTime::now()).to_string()
}

impl Service {
    /// Opens the store and restores its sessions (or loads the read-only graph).
    ///
    /// # Errors
    /// Bad settings, a store that does not open, a graph that does not load, a session that cannot be
    /// restored.
    pub fn open(config: ServerConfig) -> Result<Arc<Self>> {
        config.validate()?;
        let metrics = Arc::new(metrics::Metrics::default());
        let limiter = guard::RateLimiter::new(&config.limits);
        let limits = config.limits;
        if let Some(path) = config.graph.clone() {
            let text = std::fs::read_to_string(&path)
                .map_err(|source| ServerError::ReadGraph { path: path.clone(), source })?;
            let graph = zing3d_graph::SceneGraph::from_json_str(&text)
                .map_err(|source| ServerError::LoadGraph { path: path.clone(), source })?;
            let read_only_maps = api::load_maps_beside(&path, &graph);
            let session = Session::read_only(
                READ_ONLY_SESSION.into(),
                path,
                graph,
                Arc::clone(&metrics),
                config.limits.event_buffer,
            )?;
            let service = Self {
                config,
                store: None,
                sessions: RwLock::new(BTreeMap::from([(READ_ONLY_SESSION.to_string(), Arc::new(session))])),
                order: RwLock::new(vec![READ_ONLY_SESSION.into()]),
                metrics,
                limiter,
                body_budget: guard::body_budget(&limits),
                vlm_queries: Arc::new(tokio::sync::Semaphore::new(limits.max_vlm_queries)),
                read_only_maps,
            };
            return Ok(Arc::new(service));
        }
        let store = Arc::new(Store::open(&config.store_dir)?);
        let service = Arc::new(Self {
            config,
            store: Some(Arc::clone(&store)),
            sessions: RwLock::new(BTreeMap::new()),
            order: RwLock::new(Vec::new()),
            metrics,
            limiter,
            body_budget: guard::body_budget(&limits),
            vlm_queries: Arc::new(tokio::sync::Semaphore::new(limits.max_vlm_queries)),
            read_only_maps: Vec::new(),
        });
        for row in store.sessions()? {
            let spec = serde_json::from_str::<SessionSpec>(&row.spec).ok();
            // Finished sessions come back with their last snapshot; unfinished ones go on mapping.
            let restored = serde_json::from_str::<SessionSpec>(&row.spec)
                .map_err(ServerError::json("stored settings"))
                .and_then(|spec| {
                    let (id, at) = (row.id.clone(), row.created_at.clone());
                    service.start_session(id, at, spec, &row.state, row.finished, Build::Lazy)
                });
            let session = match restored {
                Ok(s) => {
                    tracing::info!(session = %row.id, state = %row.state, "restored");
                    s
                }
                // One session that cannot be restored must not keep the others from being served.
                Err(e) => {
                    let reason = format!("it could not be restored: {e}");
                    tracing::error!(
                        session = %row.id,
                        "{reason}; it is served as failed (fix the cause and restart, or DELETE it)"
                    );
                    Arc::new(service.broken_session(&store, &row, spec, reason)?)
                }
            };
            service.insert(session);
        }
        Ok(service)
    }

    /// A session that could not be restored, with the graph of its last snapshot when that reads.
    fn broken_session(
        &self,
        store: &Store,
        row: &zing3d_store::SessionRow,
        spec: Option<SessionSpec>,
        reason: String,
    ) -> Result<Session> {
        let stored = store
            .snapshot(&row.id)
            .ok()
            .flatten()
            .and_then(|s| zing3d_graph::SceneGraph::from_json_str(&s.graph).ok());
        let graph = match stored {
            Some(g) => g,
            None => {
                let up = spec
                    .as_ref()
                    .and_then(|s| zing3d_geometry::WorldUp::from_up(s.world_up.into()).ok())
                    .unwrap_or_default();
                zing3d_graph::SceneGraph::new(self.config.mapping.graph_config(up))
                    .map_err(ServerError::graph("a new graph"))?
            }
        };
        Session::broken(
            row.id.clone(),
            row.created_at.clone(),
            spec,
            graph,
            reason,
            Arc::clone(&self.metrics),
            self.config.limits.event_buffer,
        )
    }

    fn insert(&self, session: Arc<Session>) {
        let id = session.id.clone();
        self.sessions.write().unwrap_or_else(std::sync::PoisonError::into_inner).insert(id.clone(), session);
        self.order.write().unwrap_or_else(std::sync::PoisonError::into_inner).push(id);
    }

    pub(crate) fn start_session(
        &self,
        id: String,
        created_at: String,
        spec: SessionSpec,
        state: &str,
        finished: bool,
        build: Build,
    ) -> Result<Arc<Session>> {
        let store = self.store.clone().ok_or(ServerError::ReadOnly)?;
        let dataset = match &spec.source {
            Source::Dataset { path, .. } => Some(path.clone()),
            _ => None,
        };
        let model = spec.vlm_model.clone();
        let factory = self.config.backends.clone();
        let vlm = self.config.vlm.clone();
        let make = move || -> Result<Arc<dyn VlmBackend>> {
            let request = BackendRequest { dataset: dataset.as_deref(), model: model.as_deref() };
            match &factory {
                Some(f) => f(&request).map_err(ServerError::Backend),
                None => default_backend(&vlm, &request),
            }
        };
        let backend: session::MakeBackend = match build {
            // A new session: a VLM that cannot be built refuses it at once.
            Build::Now => {
                let built = make()?;
                Box::new(move || Ok(Arc::clone(&built)))
            }
            Build::Lazy => Box::new(move || make().map_err(|e| e.to_string())),
        };
        Session::start(
            id,
            created_at,
            spec,
            state,
            finished,
            session::LiveParts {
                store,
                backend,
                vlm: self.config.vlm.clone(),
                mapping: self.config.mapping.clone(),
                metrics: Arc::clone(&self.metrics),
                limits: self.config.limits,
                datasets_root: self.config.datasets_root.clone(),
            },
        )
    }

    /// Deletes a session: its work stops (a chunk being applied is waited for), it leaves the list,
    /// and its rows leave the store.
    ///
    /// # Errors
    /// [`ApiError`] 409 for the graph served read-only; the store's error.
    pub(crate) fn delete_session(&self, session: &Arc<Session>) -> std::result::Result<(), ApiError> {
        let Some(store) = &self.store else {
            return Err(ApiError::conflict(
                "this server serves a graph read-only (--graph); it deletes nothing",
            ));
        };
        session.stop_for_deletion();
        self.sessions.write().unwrap_or_else(std::sync::PoisonError::into_inner).remove(&session.id);
        self.order.write().unwrap_or_else(std::sync::PoisonError::into_inner).retain(|i| *i != session.id);
        match store.delete_session(&session.id) {
            // Deleted twice at once: the other request removed the rows.
            Ok(()) | Err(zing3d_store::StoreError::NotFound(_)) => {
                tracing::info!(session = %session.id, "deleted");
                Ok(())
            }
            Err(e) => Err(e.into()),
        }
    }

    /// A session by id.
    pub fn session(&self, id: &str) -> Option<Arc<Session>> {
        self.sessions.read().unwrap_or_else(std::sync::PoisonError::into_inner).get(id).cloned()
    }

    /// Every session, in creation order.
    pub fn sessions(&self) -> Vec<Arc<Session>> {
        let order = self.order.read().unwrap_or_else(std::sync::PoisonError::into_inner).clone();
        order.iter().filter_map(|id| self.session(id)).collect()
    }

    /// The settings.
    #[must_use]
    pub fn config(&self) -> &ServerConfig {
        &self.config
    }

    /// The counters.
    #[must_use]
    pub fn metrics(&self) -> &metrics::Metrics {
        &self.metrics
    }
}

/// The backend the VLM settings name, with the session's model when it chose one.
///
/// # Errors
/// [`ServerError::Vlm`]: the backend cannot be built (a missing key, a replay folder that does not
/// exist).
pub fn default_backend(vlm: &ResolvedVlmConfig, request: &BackendRequest<'_>) -> Result<Arc<dyn VlmBackend>> {
    let mut vlm = vlm.clone();
    if let Some(m) = request.model {
        vlm.model = m.to_owned();
    }
    Ok(zing3d_vlm::build_backend(&vlm)?)
}

/// When a session's VLM backend is built.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Build {
    /// Before the session starts (a new session: a VLM that cannot be built refuses it).
    Now,
    /// When a chunk first needs a VLM call (a restored session: a finished one, or one whose chunks
    /// have stored answers, needs none, and one that does fails those chunks with the reason).
    Lazy,
}

/// A service listening on a socket.
#[derive(Debug)]
pub struct RunningServer {
    /// Where it listens.
    pub addr: SocketAddr,
    /// The service.
    pub service: Arc<Service>,
    shutdown: Option<tokio::sync::oneshot::Sender<()>>,
    task: tokio::task::JoinHandle<std::io::Result<()>>,
}

impl RunningServer {
    /// Stops accepting connections, waits for the server task, and stops the sessions' work (each
    /// worker ends after its chunk; what is recorded resumes on the next start).
    pub async fn stop(mut self) {
        if let Some(tx) = self.shutdown.take() {
            let _ = tx.send(());
        }
        let _ = (&mut self.task).await;
        for s in self.service.sessions() {
            s.stop_work();
        }
    }
}

/// Opens the service and serves it on the current tokio runtime (a multi-threaded one).
///
/// # Errors
/// As [`Service::open`]; [`ServerError::Io`] when the address cannot be bound.
pub async fn start(config: ServerConfig) -> Result<RunningServer> {
    let addr = SocketAddr::new(config.bind, config.port);
    // Bind first: a server that cannot listen must not touch the store (restoring sessions starts
    // their work).
    let listener = tokio::net::TcpListener::bind(addr)
        .await
        .map_err(|source| ServerError::Io { addr: addr.to_string(), source })?;
    let service = tokio::task::spawn_blocking(move || Service::open(config))
        .await
        .map_err(|e| ServerError::Config(format!("opening the service failed: {e}")))??;
    let local = listener.local_addr().map_err(|source| ServerError::Io { addr: addr.to_string(), source })?;
    let app = api::router(Arc::clone(&service));
    let (tx, rx) = tokio::sync::oneshot::channel::<()>();
    let limits = service.config().limits;
    let task =
        tokio::spawn(accept::serve_connections(listener, app, limits, Arc::clone(&service.metrics), rx));
    Ok(RunningServer { addr: local, service, shutdown: Some(tx), task })
}

/// Serves until ctrl-c (the CLI's `zing3d serve`): opens the service, binds, logs the address.
///
/// # Errors
/// As [`start`], or the server failing.
pub async fn serve(config: ServerConfig) -> Result<()> {
    let running = start(config).await?;
    tracing::info!("zing3d serve: http://{}/ (API under /api/v1)", running.addr);
    eprintln!("zing3d serve: listening on http://{}/ (ctrl-c stops)", running.addr);
    let _ = tokio::signal::ctrl_c().await;
    eprintln!("stopping");
    running.stop().await;
    Ok(())
}
