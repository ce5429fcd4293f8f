//! Errors of the evaluation crate.

use std::path::PathBuf;

/// What can go wrong while loading ground truth or reference chunks.
#[derive(Debug, thiserror::Error)]
pub enum EvalError {
    /// A file or directory could not be read.
    #[error("cannot read {path}: {source}")]
    Io {
        /// The file or directory.
        path: PathBuf,
        /// The underlying error.
        #[source]
        source: std::io::Error,
    },
    /// A file is not valid JSON of the expected shape.
    #[error("cannot parse {path}: {source}")]
    Json {
        /// The file (`<string>` when parsed from memory).
        path: PathBuf,
        /// The underlying error.
        #[source]
        source: serde_json::Error,
    },
    /// The inventory breaks one of its rules (unique non-empty gids, each member in one entry).
    #[error("invalid inventory: {0}")]
    InvalidInventory(String),
    /// A scene truth file breaks its format (header, references between objects and rooms).
    #[error("invalid scene truth: {0}")]
    InvalidTruth(String),
    /// A directory holds no `chunk_NN.json` file.
    #[error("no chunk_NN.json files in {dir}")]
    NoChunks {
        /// The directory searched.
        dir: PathBuf,
    },
}

/// Result with [`EvalError`].
pub type Result<T> = std::result::Result<T, EvalError>;
