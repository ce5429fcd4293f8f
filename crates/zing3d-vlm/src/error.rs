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
    /// A replay answer file is larger than an answer may be: refused by its size, unread.
    #[error(
        "replay answer {path} is {bytes} bytes, over the limit of {limit} (limits.max_answer_bytes): refused \
         unread"
    )]
    ReplayTooLarge {
        /// The file.
        path: PathBuf,
        /// Its size, bytes.
        bytes: u64,
        /// The largest answer, bytes.
        limit: usize,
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

/// A run of at least this many leading characters of a secret is redacted too (a provider or a proxy
/// that echoes a cut key: "key sk-abcdefghij... is invalid").
pub const SECRET_PREFIX_CHARS: usize = 8;

/// Replaces every occurrence of each secret in `text` by `***`, and every run of its first
/// [`SECRET_PREFIX_CHARS`] characters or more (a cut copy of it).
///
/// Used on every string that may echo request data before it goes into an [`Error`], a log line or
/// a cache file, and before it is cut to a length (a cut could leave a prefix no whole-key match
/// finds). Empty secrets are ignored.
#[must_use]
pub fn redact(text: &str, secrets: &[&str]) -> String {
    let mut out = text.to_owned();
    for secret in secrets.iter().filter(|s| !s.is_empty()) {
        out = out.replace(secret, "***");
        let chars: Vec<char> = secret.chars().collect();
        if chars.len() <= SECRET_PREFIX_CHARS {
            continue;
        }
        let head: String = chars[..SECRET_PREFIX_CHARS].iter().collect();
        let mut cleaned = String::with_capacity(out.len());
        let mut rest = out.as_str();
        while let Some(at) = rest.find(&head) {
            cleaned.push_str(&rest[..at]);
            // The longest run of the secret's characters from here.
            let run: usize =
                rest[at..].chars().zip(&chars).take_while(|(a, b)| a == *b).map(|(a, _)| a.len_utf8()).sum();
            cleaned.push_str("***");
            rest = &rest[at + run..];
        }
        cleaned.push_str(rest);
        out = cleaned;
    }
    out
}

impl Error {
    /// The same error with every secret (and cut copy of one) redacted from its texts ([`redact`]):
    /// for errors built from what a provider said (a block reason, a refusal, an answer).
    #[must_use]
    pub fn redacted(self, secrets: &[&str]) -> Self {
        let r = |t: String| redact(&t, secrets);
        match self {
            Self::Config(t) => Self::Config(r(t)),
            Self::Http { backend, status, body, requests } => {
                Self::Http { backend, status, body: r(body), requests }
            }
            Self::Timeout { backend, detail, requests } => {
                Self::Timeout { backend, detail: r(detail), requests }
            }
            Self::Unreachable { backend, detail, requests } => {
                Self::Unreachable { backend, detail: r(detail), requests }
            }
            Self::BadResponse { backend, detail, requests } => {
                Self::BadResponse { backend, detail: r(detail), requests }
            }
            Self::AnswerNotJson(t) => Self::AnswerNotJson(r(t)),
            Self::AnswerInvalid(t) => Self::AnswerInvalid(r(t)),
            Self::Image { context, detail } => Self::Image { context: r(context), detail: r(detail) },
            Self::Document { path, detail } => Self::Document { path, detail: r(detail) },
            Self::Prompt { version, detail } => Self::Prompt { version, detail: r(detail) },
            Self::Runtime(t) => Self::Runtime(r(t)),
            other @ (Self::MissingApiKey { .. }
            | Self::ReplayMissing { .. }
            | Self::ReplayTooLarge { .. }
            | Self::Io { .. }) => other,
        }
    }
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
    fn a_cut_copy_of_the_key_is_redacted_and_an_error_built_from_provider_text_too() {
        // Issue 22, item 15: a key across the 500-character cut of an error body leaked its first
        // characters; a block reason or refusal that echoes the key was kept whole.
        let key = "sk-SECRETKEY0123456789abcdef";
        assert_eq!(redact("bad key sk-SECRETKEY01 (cut)", &[key]), "bad key *** (cut)");
        assert_eq!(redact(&format!("{key}{key}x"), &[key]), "******x");
        assert_eq!(redact("sk-SECR is short of the prefix", &[key]), "sk-SECR is short of the prefix");
        let e = Error::BadResponse {
            backend: "gemini".into(),
            detail: format!("no answer: blocked for {key}"),
            requests: 1,
        };
        let text = e.redacted(&[key]).to_string();
        assert!(!text.contains("SECRETKEY") && text.contains("blocked for ***"), "{text}");
        let e = Error::AnswerInvalid(format!("at {}", &key[..12])).redacted(&[key]);
        assert!(!e.to_string().contains("SECRETK"), "{e}");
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
