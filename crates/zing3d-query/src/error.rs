//! Errors of the query layer.

/// What can go wrong answering a query or reading a map.
#[derive(Debug, thiserror::Error)]
pub enum QueryError {
    /// A map file is malformed.
    #[error("bad map {what}: {message}")]
    Map {
        /// Which file or field.
        what: String,
        /// What is wrong.
        message: String,
    },
    /// The query names nothing in the graph.
    #[error("no object in the graph matches {0:?}")]
    NoGoal(String),
    /// The query's goal is a room the graph does not have.
    #[error("the graph has no {room} (its rooms: {})", if known.is_empty() { "none".to_string() } else { known.join(", ") })]
    NoRoom {
        /// The room asked for.
        room: String,
        /// The graph's rooms.
        known: Vec<String>,
    },
    /// An argument is out of range.
    #[error("{0}")]
    InvalidArgument(String),
    /// Reading or writing a stream failed.
    #[error(transparent)]
    Io(#[from] std::io::Error),
}

/// Result alias of the query layer.
pub type Result<T> = std::result::Result<T, QueryError>;
