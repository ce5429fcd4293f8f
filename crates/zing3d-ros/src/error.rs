//! The crate's one error type.

/// Everything that can go wrong reading a bag or writing markers.
#[derive(Debug, thiserror::Error)]
pub enum RosError {
    /// Reading the bag's bytes failed.
    #[error("cannot read the bag: {0}")]
    Io(#[from] std::io::Error),
    /// The container is not MCAP, or a record is malformed.
    #[error("not a readable MCAP file: {0}")]
    Container(String),
    /// A message's bytes do not decode as its type.
    #[error("cannot decode a {type_name} message on {topic}: {message}")]
    Decode {
        /// The topic.
        topic: String,
        /// The message type (`sensor_msgs/msg/Image`).
        type_name: String,
        /// What was wrong.
        message: String,
    },
    /// The bag holds nothing usable for the request (no image topics, ambiguous topics, no poses).
    #[error("{0}")]
    Content(String),
    /// A frame could not be read (an image that does not decode, an unsupported encoding).
    #[error("{0}")]
    Frame(String),
    /// Writing an MCAP file failed.
    #[error("cannot write MCAP: {0}")]
    Write(String),
}

/// The crate's result type.
pub type Result<T> = std::result::Result<T, RosError>;

impl From<mcap::McapError> for RosError {
    fn from(e: mcap::McapError) -> Self {
        Self::Container(e.to_string())
    }
}
