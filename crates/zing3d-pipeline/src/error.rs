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
