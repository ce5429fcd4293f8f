//! The crate's one error type.

use std::path::PathBuf;

/// Result alias used throughout the crate.
pub type Result<T, E = Error> = std::result::Result<T, E>;

/// Everything that can go wrong in the VLM layer.
///
/// No variant ever carries an API key: messages that may echo request data (HTTP bodies, transport
/// errors) are passed through [`crate::redact`] before they are stored here.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// The configuration is inconsistent or names something unknown.
    #[error("invalid VLM config: {0}")]
    Config(String),
    /// A network backend needs an API key and none was found.
    #[error("no API key for backend `{backend}`: set {env_var} or `api_key` in the config file")]
    MissingApiKey {
        /// Backend name (`gemini`, `openai`).
        backend: String,
        /// Environment variable that would have supplied the key.
        env_var: String,
    },
    /// The server answered with a non-success status after all retries.
    #[error("HTTP {status} from {backend}: {body}")]
    Http {
        /// Backend name.
        backend: String,
        /// HTTP status code.
        status: u16,
        /// Start of the response body, redacted.
        body: String,
        /// HTTP requests made before giving up (retries included; 0 when none was sent).
        requests: u32,
    },
    /// The request did not complete in time (connect or read timeout).
    #[error("request to {backend} timed out: {detail}")]
    Timeout {
        /// Backend name.
        backend: String,
        /// What timed out, redacted.
        detail: String,
        /// HTTP requests made before giving up (retries included; 0 when none was sent).
        requests: u32,
    },
    /// The server could not be reached or the connection broke.
    #[error("cannot reach {backend}: {detail}")]
    Unreachable {
        /// Backend name.
        backend: String,
        /// Transport error, redacted.
        detail: String,
        /// HTTP requests made before giving up (retries included; 0 when none was sent).
        requests: u32,
    },
    /// The HTTP response had an unexpected shape (no candidates, no choices, not JSON).
    #[error("unexpected response from {backend}: {detail}")]
    BadResponse {
        /// Backend name.
        backend: String,
        /// What was wrong.
        detail: String,
        /// HTTP requests made before giving up (retries included; 0 when none was sent).
        requests: u32,
    },
    /// The model's answer could not be read as JSON even after repair.
    #[error("answer is not JSON: {0}")]
    AnswerNotJson(String),
    /// The model's answer is JSON but does not follow the 2D scene graph format.
    #[error("answer does not follow the format: {0}")]
    AnswerInvalid(String),
    /// An image could not be encoded or decoded.
    #[error("image error ({context}): {detail}")]
    Image {
        /// Which image (frame name, mask of object N).
        context: String,
        /// Decoder or encoder message.
        detail: String,
    },
    /// A replay directory has no answer for a chunk.
    #[error("replay has no answer for chunk {chunk_index}: {path} is missing")]
    ReplayMissing {
        /// Chunk asked for.
        chunk_index: usize,
        /// File that would hold it.
        path: PathBuf,
    },
    /// A file could not be read or written.
    #[error("{action} {path}: {source}")]
    Io {
        /// What was being done ("read", "write", "create dir").
        action: &'static str,
        /// The file.
        path: PathBuf,
        /// The OS error.
        #[source]
        source: std::io::Error,
    },
    /// A JSON or TOML document (cache entry, config file) could not be read.
    #[error("cannot parse {path}: {detail}")]
    Document {
        /// The file.
        path: PathBuf,
        /// Parser message.
        detail: String,
    },
    /// A prompt template could not be rendered.
    #[error("prompt `{version}`: {detail}")]
    Prompt {
        /// Prompt version, e.g. `chunk_2dsg.v1`.
        version: String,
        /// What was wrong.
        detail: String,
    },
    /// The async runtime could not be created.
    #[error("cannot start async runtime: {0}")]
    Runtime(String),
}

impl Error {
    /// HTTP requests a failed call made (retries included); 0 for errors that sent none.
    #[must_use]
    pub fn http_requests(&self) -> u32 {
        match self {
            Self::Http { requests, .. }
            | Self::Timeout { requests, .. }
            | Self::Unreachable { requests, .. }
            | Self::BadResponse { requests, .. } => *requests,
            _ => 0,
        }
    }

    /// Sets the request count of a network error (after its retries).
    #[must_use]
    #[cfg(feature = "http")]
    pub(crate) fn with_requests(mut self, n: u32) -> Self {
        if let Self::Http { requests, .. }
        | Self::Timeout { requests, .. }
        | Self::Unreachable { requests, .. }
        | Self::BadResponse { requests, .. } = &mut self
        {
            *requests = n;
        }
        self
    }

    /// True when retrying the same request later may succeed (429, 5xx, timeouts, broken connections).
    #[must_use]
    pub fn is_transient(&self) -> bool {
        match self {
            Self::Http { status, .. } => *status == 429 || (500..=599).contains(status),
            Self::Timeout { .. } | Self::Unreachable { .. } => true,
            _ => false,
        }
    }
}

/// Replaces every occurrence of each secret in `text` by `***`.
///
/// Used on every string that may echo request data before it goes into an [`Error`], a log line or
/// a cache file. Empty secrets are ignored.
#[must_use]
pub fn redact(text: &str, secrets: &[&str]) -> String {
    let mut out = text.to_owned();
    for secret in secrets {
        if !secret.is_empty() {
            out = out.replace(secret, "***");
        }
    }
    out
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;

    #[test]
    fn redact_removes_every_occurrence() {
        assert_eq!(redact("key=abc&k2=abc", &["abc"]), "key=***&k2=***");
        assert_eq!(redact("nothing", &[""]), "nothing");
    }

    #[test]
    fn transient_classification() {
        let http =
            |status| Error::Http { backend: "gemini".into(), status, body: String::new(), requests: 1 };
        assert!(http(429).is_transient());
        assert!(http(503).is_transient());
        assert!(!http(400).is_transient());
        assert!(!http(404).is_transient());
        assert!(!Error::AnswerInvalid("x".into()).is_transient());
    }
}
