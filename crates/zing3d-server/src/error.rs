//! The crate's errors: [`ServerError`] for starting and running the service, [`ApiError`] for one
//! request's answer (a status code and a message, sent as JSON).

use axum::http::StatusCode;
use axum::response::{IntoResponse, Response};

use crate::body::{ErrorBody, ErrorDetail};

/// Why a session's VLM backend could not be built (the error of a [`crate::BackendFactory`]).
pub type BackendError = Box<dyn std::error::Error + Send + Sync>;

/// Errors of the service.
#[derive(Debug, thiserror::Error)]
pub enum ServerError {
    /// The settings are not usable (a non-loopback bind without a token, a zero limit).
    #[error("{0}")]
    Config(String),
    /// The store failed.
    #[error(transparent)]
    Store(#[from] zing3d_store::StoreError),
    /// The read-only graph file could not be read.
    #[error("cannot read the graph {path}: {source}")]
    ReadGraph {
        /// Its file.
        path: std::path::PathBuf,
        /// Why.
        source: std::io::Error,
    },
    /// The read-only graph file could not be loaded.
    #[error("cannot load the graph {path}: {source}")]
    LoadGraph {
        /// Its file.
        path: std::path::PathBuf,
        /// Why.
        source: zing3d_graph::GraphError,
    },
    /// A graph failed: a stored snapshot that does not load, a new graph, a graph that does not save.
    #[error("{what}: {source}")]
    Graph {
        /// Which graph, doing what.
        what: &'static str,
        /// Why.
        source: zing3d_graph::GraphError,
    },
    /// JSON the service keeps (settings, engine state, chunk records, answers) did not encode or decode.
    #[error("{what}: {source}")]
    Json {
        /// Which JSON, doing what.
        what: &'static str,
        /// Why.
        source: serde_json::Error,
    },
    /// The socket could not be bound or served.
    #[error("cannot serve on {addr}: {source}")]
    Io {
        /// The address.
        addr: String,
        /// Why.
        source: std::io::Error,
    },
    /// A thread of the service could not be started.
    #[error("cannot start {what}: {source}")]
    Thread {
        /// Which thread.
        what: &'static str,
        /// Why.
        source: std::io::Error,
    },
    /// A session could not be restored from the store.
    #[error("session {id}: {source}")]
    Session {
        /// The session.
        id: String,
        /// Why.
        source: Box<ServerError>,
    },
    /// This server serves a graph read-only: it has no store and maps no sessions.
    #[error("this server serves a graph read-only")]
    ReadOnly,
    /// A session's `world_up` is not a direction.
    #[error("world_up: {0}")]
    WorldUp(#[source] zing3d_geometry::GeometryError),
    /// A dataset on the server's disk could not be opened or read.
    #[error(transparent)]
    Dataset(#[from] zing3d_datasets::DatasetError),
    /// The VLM settings or runner failed.
    #[error(transparent)]
    Vlm(#[from] zing3d_vlm::Error),
    /// The session's VLM backend could not be built.
    #[error("{0}")]
    Backend(BackendError),
    /// The engine could not be created or restored.
    #[error(transparent)]
    Mapping(#[from] zing3d_mapping::MappingError),
    /// Applying a chunk's answer failed (not the chunk: the engine).
    #[error(transparent)]
    Pipeline(#[from] zing3d_pipeline::PipelineError),
    /// Geometry that is not valid (a stored frame's depth values).
    #[error(transparent)]
    Geometry(#[from] zing3d_geometry::GeometryError),
    /// A stored frame did not decode (the readers' decoders report a message).
    #[error("{0}")]
    Frame(String),
}

impl ServerError {
    /// A [`ServerError::Json`] naming what was being encoded or decoded.
    pub(crate) fn json(what: &'static str) -> impl FnOnce(serde_json::Error) -> Self {
        move |source| Self::Json { what, source }
    }

    /// A [`ServerError::Graph`] naming the graph and what was done with it.
    pub(crate) fn graph(what: &'static str) -> impl FnOnce(zing3d_graph::GraphError) -> Self {
        move |source| Self::Graph { what, source }
    }
}

/// The crate's result.
pub type Result<T, E = ServerError> = std::result::Result<T, E>;

/// One request's failure: sent as `{"error": {"status": 404, "code": "not_found", "message": "..."}}`.
/// Messages name the field or the item; they never hold a stack trace, a path outside the request or a
/// secret.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ApiError {
    /// The HTTP status.
    pub status: StatusCode,
    /// What went wrong, for people.
    pub message: String,
}

impl ApiError {
    /// An error of any status.
    pub fn new(status: StatusCode, message: impl Into<String>) -> Self {
        Self { status, message: message.into() }
    }
    /// 400: the request is malformed.
    pub fn bad_request(message: impl Into<String>) -> Self {
        Self::new(StatusCode::BAD_REQUEST, message)
    }
    /// 404: no such session or resource.
    pub fn not_found(message: impl Into<String>) -> Self {
        Self::new(StatusCode::NOT_FOUND, message)
    }
    /// 409: the request conflicts with the session's state (a frame out of order, a finished session).
    pub fn conflict(message: impl Into<String>) -> Self {
        Self::new(StatusCode::CONFLICT, message)
    }
    /// 403: not allowed for this server (a dataset outside `--datasets`).
    pub fn forbidden(message: impl Into<String>) -> Self {
        Self::new(StatusCode::FORBIDDEN, message)
    }
    /// 413: a body or an image over the limits.
    pub fn too_large(message: impl Into<String>) -> Self {
        Self::new(StatusCode::PAYLOAD_TOO_LARGE, message)
    }
    /// 422: well-formed but invalid values (a NaN pose, images of the wrong size).
    pub fn unprocessable(message: impl Into<String>) -> Self {
        Self::new(StatusCode::UNPROCESSABLE_ENTITY, message)
    }
    /// 500: the server failed; the message says what, not how.
    pub fn internal(message: impl Into<String>) -> Self {
        Self::new(StatusCode::INTERNAL_SERVER_ERROR, message)
    }
    /// 503: the server cannot take it now (the store failed, the session stopped).
    pub fn unavailable(message: impl Into<String>) -> Self {
        Self::new(StatusCode::SERVICE_UNAVAILABLE, message)
    }

    /// The error's JSON body.
    #[must_use]
    pub fn body(&self) -> ErrorBody<'_> {
        ErrorBody {
            error: ErrorDetail {
                status: self.status.as_u16(),
                code: code_of(self.status),
                message: &self.message,
            },
        }
    }
}

/// A short machine-readable name of a status.
pub(crate) fn code_of(status: StatusCode) -> String {
    status.canonical_reason().unwrap_or("error").to_ascii_lowercase().replace([' ', '-'], "_")
}

impl std::fmt::Display for ApiError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{}: {}", self.status.as_u16(), self.message)
    }
}

impl IntoResponse for ApiError {
    fn into_response(self) -> Response {
        (self.status, axum::Json(self.body())).into_response()
    }
}

impl From<zing3d_store::StoreError> for ApiError {
    fn from(e: zing3d_store::StoreError) -> Self {
        tracing::error!("store: {e}");
        match e {
            zing3d_store::StoreError::Conflict(m) => Self::conflict(m),
            zing3d_store::StoreError::NotFound(m) => Self::not_found(m),
            _ => Self::unavailable("the store failed; see the server's log"),
        }
    }
}
