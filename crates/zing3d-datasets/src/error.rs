//! The datasets crate's error type. Every variant names the file (and frame, where there is one).

use std::path::PathBuf;

/// Errors raised while detecting, indexing or reading a dataset.
#[derive(Debug, thiserror::Error)]
pub enum DatasetError {
    /// A file or directory could not be read.
    #[error("{path}: {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// The cause.
        source: std::io::Error,
    },
    /// A required file is absent.
    #[error("{path}: missing ({what})")]
    Missing {
        /// The file that should exist.
        path: PathBuf,
        /// What it would have held.
        what: String,
    },
    /// An image file that could not be decoded.
    #[error("{path}: cannot decode image: {message}")]
    Image {
        /// The file.
        path: PathBuf,
        /// The decoder's message.
        message: String,
    },
    /// A text or JSON file with content that does not parse.
    #[error("{path}{}: {message}", line.map(|l| format!(":{l}")).unwrap_or_default())]
    Parse {
        /// The file.
        path: PathBuf,
        /// 1-based line, where known.
        line: Option<usize>,
        /// What is wrong.
        message: String,
    },
    /// A frame whose data is inconsistent (wrong image size, non-finite pose, ...).
    #[error("frame {frame} ({path}): {message}")]
    BadFrame {
        /// Index of the frame in the dataset's own numbering.
        frame: usize,
        /// The offending file.
        path: PathBuf,
        /// What is wrong.
        message: String,
    },
    /// No reader recognised the directory layout.
    #[error("{path}: no known dataset layout found (looked for: {tried})")]
    NotDetected {
        /// The directory.
        path: PathBuf,
        /// The layouts that were tried.
        tried: String,
    },
    /// The dataset holds no frame (after the read options were applied).
    #[error("{path}: no frames to read{}", if reason.is_empty() { String::new() } else { format!(" ({reason})") })]
    Empty {
        /// The dataset root.
        path: PathBuf,
        /// Why, when known.
        reason: String,
    },
    /// A file outside the folder the dataset's reads are confined to (`ReadOptions::confine_to`),
    /// through `..` or a link.
    #[error("{path}: outside {root}, the folder this dataset may read (a `..` or a link leads out of it)")]
    Outside {
        /// The file as the dataset names it.
        path: PathBuf,
        /// The folder reads are confined to.
        root: PathBuf,
    },
    /// A ROS 2 bag that cannot give frames (not MCAP, no usable topics, no poses).
    #[error("{path}: {message}")]
    Bag {
        /// The bag.
        path: PathBuf,
        /// What is wrong, with the candidates where a choice failed.
        message: String,
    },
    /// Read options that make no sense (stride 0, start after end).
    #[error("invalid read options: {0}")]
    Options(String),
}

/// Result alias for this crate.
pub type Result<T, E = DatasetError> = std::result::Result<T, E>;

pub(crate) fn io_err(path: impl Into<PathBuf>) -> impl FnOnce(std::io::Error) -> DatasetError {
    let path = path.into();
    move |source| DatasetError::Io { path, source }
}

pub(crate) fn parse_err(
    path: impl Into<PathBuf>,
    line: Option<usize>,
    message: impl Into<String>,
) -> DatasetError {
    DatasetError::Parse { path: path.into(), line, message: message.into() }
}
