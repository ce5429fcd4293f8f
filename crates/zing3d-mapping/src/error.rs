//! The mapping crate's error type.

/// Errors of the mapping engine. Bad observations are warnings, not errors: these are programming or
/// configuration faults.
#[derive(Debug, thiserror::Error)]
pub enum MappingError {
    /// A configuration value out of range.
    #[error("invalid mapping configuration: {0}")]
    Config(String),
    /// The scene graph refused an operation.
    #[error("scene graph: {0}")]
    Graph(#[from] zing3d_graph::GraphError),
    /// A geometry routine refused its input.
    #[error("geometry: {0}")]
    Geometry(#[from] zing3d_geometry::GeometryError),
    /// An engine settings file could not be read.
    #[error("cannot read engine settings {}: {source}", path.display())]
    Io {
        /// The file.
        path: std::path::PathBuf,
        /// The OS error.
        #[source]
        source: std::io::Error,
    },
    /// An engine settings file is not valid TOML for [`crate::MappingConfig`], or a value is out of
    /// range.
    #[error("bad engine settings in {}: {detail}", path.display())]
    Document {
        /// The file.
        path: std::path::PathBuf,
        /// What is wrong.
        detail: String,
    },
    /// A chunk's frames do not match its 2D scene graph.
    #[error("chunk {chunk}: {message}")]
    Chunk {
        /// The chunk index.
        chunk: usize,
        /// What is wrong.
        message: String,
    },
}

/// Result alias for this crate.
pub type Result<T, E = MappingError> = std::result::Result<T, E>;
