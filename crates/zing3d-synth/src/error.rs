//! Errors of the synthetic-scene crate.

use std::path::PathBuf;

/// What can go wrong while generating, writing or simulating.
#[derive(Debug, thiserror::Error)]
pub enum SynthError {
    /// A setting is out of range.
    #[error("invalid synthetic-scene setting: {0}")]
    Config(String),
    /// A file could not be read or written.
    #[error("cannot {action} {path}: {source}")]
    Io {
        /// What was being done.
        action: &'static str,
        /// The file.
        path: PathBuf,
        /// The underlying error.
        #[source]
        source: std::io::Error,
    },
    /// An image could not be encoded or decoded.
    #[error("image {path}: {message}")]
    Image {
        /// The file.
        path: PathBuf,
        /// What went wrong.
        message: String,
    },
    /// The dataset the simulator was pointed at is not a synthetic one (no truth, no instances).
    #[error("not a synthetic dataset: {0}")]
    NotSynthetic(String),
    /// Serialization failed.
    #[error("cannot serialize {what}: {message}")]
    Serialize {
        /// What.
        what: &'static str,
        /// Why.
        message: String,
    },
    /// Ground truth could not be read.
    #[error(transparent)]
    Truth(#[from] zing3d_eval::EvalError),
    /// The dataset could not be read.
    #[error(transparent)]
    Dataset(#[from] zing3d_datasets::DatasetError),
}

impl SynthError {
    pub(crate) fn io(action: &'static str, path: &std::path::Path, source: std::io::Error) -> Self {
        Self::Io { action, path: path.to_path_buf(), source }
    }
}

/// Result with [`SynthError`].
pub type Result<T> = std::result::Result<T, SynthError>;
