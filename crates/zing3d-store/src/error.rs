//! The crate's error.

use std::path::PathBuf;

/// Errors of the store.
#[derive(Debug, thiserror::Error)]
pub enum StoreError {
    /// SQLite failed (the message names the operation).
    #[error("store {path}: {action}: {source}")]
    Sqlite {
        /// The database file.
        path: PathBuf,
        /// What was being done.
        action: &'static str,
        /// SQLite's error.
        source: rusqlite::Error,
    },
    /// The folder could not be created.
    #[error("cannot create the store folder {path}: {source}")]
    Io {
        /// The folder.
        path: PathBuf,
        /// Why.
        source: std::io::Error,
    },
    /// Another process owns the store (a second `zing3d serve` on one `--store`).
    #[error(
        "the store {dir} is in use by another zing3d process{}: a store has one owner; stop that one, or give this one another --store",
        if holder.is_empty() { String::new() } else { format!(" (pid {holder})") }
    )]
    Locked {
        /// The store folder.
        dir: PathBuf,
        /// What the lock file says of its holder (its process id), if anything.
        holder: String,
    },
    /// The file was written by a newer zing3d.
    #[error("store {path} has schema version {found}; this zing3d knows versions up to {known}")]
    NewerSchema {
        /// The database file.
        path: PathBuf,
        /// Its schema version.
        found: u32,
        /// The newest this build knows.
        known: u32,
    },
    /// A row the caller names does not exist.
    #[error("{0}")]
    NotFound(String),
    /// The caller broke an invariant (a duplicate frame, a version out of order).
    #[error("{0}")]
    Conflict(String),
}

/// The crate's result.
pub type Result<T> = std::result::Result<T, StoreError>;
