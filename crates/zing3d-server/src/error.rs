//! The crate's errors: [`ServerError`] for starting and running the service, [`ApiError`] for one
//! request's answer (a status code and a message, sent as JSON).

use axum::http::StatusCode;
use axum::response::{IntoResponse, Response};

/// Errors of the service.
#[derive(Debug, thiserror::Error)]
pub enum ServerError {
    /// The settings are not usable (a non-loopback bind without a token, a zero limit).
    #[error("{0}")]
    Config(String),
    /// The store failed.
    #[error(transparent)]
    Store(#[from] zing3d_store::StoreError),
    /// The read-only graph could not be loaded.
    #[error("cannot load the graph {path}: {message}")]
    Graph {
        /// Its file.
        path: std::path::PathBuf,
        /// Why.
        message: String,
    },
    /// The socket could not be bound or served.
    #[error("cannot serve on {addr}: {source}")]
    Io {
        /// The address.
        addr: String,
        /// Why.
        source: std::io::Error,
    },
    /// A session could not be restored from the store.
    #[error("session {id}: {message}")]
    Session {
        /// The session.
        id: String,
        /// Why.
        message: String,
    },
}

/// The crate's result.
pub type Result<T> = std::result::Result<T, ServerError>;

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
    /// 400: the request is malformed.
    pub fn bad_request(message: impl Into<String>) -> Self {
        Self { status: StatusCode::BAD_REQUEST, message: message.into() }
    }
    /// 404: no such session or resource.
    pub fn not_found(message: impl Into<String>) -> Self {
        Self { status: StatusCode::NOT_FOUND, message: message.into() }
    }
    /// 409: the request conflicts with the session's state (a frame out of order, a finished session).
    pub fn conflict(message: impl Into<String>) -> Self {
        Self { status: StatusCode::CONFLICT, message: message.into() }
    }
    /// 403: not allowed for this server (a dataset outside `--datasets`).
    pub fn forbidden(message: impl Into<String>) -> Self {
        Self { status: StatusCode::FORBIDDEN, message: message.into() }
    }
    /// 413: a body or an image over the limits.
    pub fn too_large(message: impl Into<String>) -> Self {
        Self { status: StatusCode::PAYLOAD_TOO_LARGE, message: message.into() }
    }
    /// 422: well-formed but invalid values (a NaN pose, images of the wrong size).
    pub fn unprocessable(message: impl Into<String>) -> Self {
        Self { status: StatusCode::UNPROCESSABLE_ENTITY, message: message.into() }
    }
    /// 500: the server failed; the message says what, not how.
    pub fn internal(message: impl Into<String>) -> Self {
        Self { status: StatusCode::INTERNAL_SERVER_ERROR, message: message.into() }
    }
    /// 503: the server cannot take it now (the store failed, the session stopped).
    pub fn unavailable(message: impl Into<String>) -> Self {
        Self { status: StatusCode::SERVICE_UNAVAILABLE, message: message.into() }
    }

    /// The error's JSON body.
    #[must_use]
    pub fn body(status: StatusCode, message: &str) -> serde_json::Value {
        serde_json::json!({ "error": { "status": status.as_u16(), "code": code_of(status), "message": message } })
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
        (self.status, axum::Json(Self::body(self.status, &self.message))).into_response()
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
