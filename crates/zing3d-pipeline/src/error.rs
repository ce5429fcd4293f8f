//! The pipeline's error type.

use std::path::{Path, PathBuf};

/// Errors that stop a build. Per-chunk failures (VLM errors, bad frames) are recorded, not raised.
#[derive(Debug, thiserror::Error)]
pub enum PipelineError {
    /// Bad options.
    #[error("invalid build options: {0}")]
    Options(String),
    /// The dataset could not be opened.
    #[error(transparent)]
    Dataset(#[from] zing3d_datasets::DatasetError),
    /// The VLM layer could not be set up.
    #[error(transparent)]
    Vlm(#[from] zing3d_vlm::Error),
    /// The engine refused a chunk.
    #[error(transparent)]
    Mapping(#[from] zing3d_mapping::MappingError),
    /// The graph could not be (de)serialized.
    #[error(transparent)]
    Graph(#[from] zing3d_graph::GraphError),
    /// The viewer page could not be made.
    #[error(transparent)]
    Viewer(#[from] zing3d_viewer::ViewerError),
    /// A traversability map that does not read.
    #[error("map {path}: {message}")]
    Map {
        /// The map's YAML file.
        path: PathBuf,
        /// What is wrong.
        message: String,
    },
    /// A file could not be read or written.
    #[error("cannot {action} {path}: {source}")]
    Io {
        /// What was attempted.
        action: &'static str,
        /// The file.
        path: PathBuf,
        /// The cause.
        source: std::io::Error,
    },
    /// A frame that cannot be read, in a strict run: the run stops before its chunk.
    #[error(
        "chunk {chunk}: {source}; the chunks before it are applied and saved; fix or remove the frame, or \
         read with --lenient to leave unreadable frames out, then --resume"
    )]
    Frame {
        /// The chunk the frame belongs to.
        chunk: usize,
        /// What is wrong with the frame.
        source: zing3d_datasets::DatasetError,
    },
    /// `--resume` with options other than those of the run that wrote the checkpoint.
    #[error(
        "{path} was written by a run with other settings; resuming would mix the two runs: {}. \
         Resume with the same settings, or start afresh without --resume (or in another --out)",
        differences.join("; ")
    )]
    ResumeMismatch {
        /// The checkpoint.
        path: PathBuf,
        /// What differs, one `key: checkpoint X, now Y` per entry.
        differences: Vec<String>,
    },
    /// A checkpoint that cannot be used.
    #[error("checkpoint {path}: {message}")]
    Checkpoint {
        /// The file.
        path: PathBuf,
        /// What is wrong.
        message: String,
    },
}

impl PipelineError {
    pub(crate) fn io(action: &'static str, path: &Path, source: std::io::Error) -> Self {
        Self::Io { action, path: path.to_path_buf(), source }
    }
}

/// Result alias for this crate.
pub type Result<T, E = PipelineError> = std::result::Result<T, E>;
