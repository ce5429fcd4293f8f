//! zing3d's durable store for the live service: sessions, frames, chunk answers, graph versions and the
//! change log, in one SQLite database.
//!
//! # Concepts
//! - **One file, WAL mode, full sync.** [`Store::open`] creates `DIR/zing3d.sqlite3` in write-ahead-log
//!   mode with `synchronous = FULL`, so a write that returned is on disk: a `kill -9` (or a power cut)
//!   after it loses nothing. Every method is one transaction.
//! - **Versioned schema.** `PRAGMA user_version` holds the schema version; [`Store::open`] applies the
//!   migrations in [`MIGRATIONS`] that the file lacks, each in its own transaction, and refuses a file
//!   written by a newer zing3d ([`StoreError::NewerSchema`]).
//! - **Rows, not types.** The store keeps what the service hands it: ids, numbers, JSON text and image
//!   bytes. It knows nothing of graphs or VLMs, so the service owns the meaning of each column.
//! - **Images live only as long as their chunk needs them.** [`Store::commit_version`] deletes the image
//!   bytes of the chunk it records (unless the session keeps images); the frame's row (name, timestamp,
//!   pose) stays.
//!
//! ```
//! use zing3d_store::{FrameRow, NewSession, Store};
//! let dir = tempfile::tempdir()?;
//! let store = Store::open(dir.path())?;
//! store.create_session(&NewSession { id: "s1".into(), created_at: "2026-12-17T10:00:00Z".into(), spec: "{}".into() })?;
//! store.insert_frame(&FrameRow { session_id: "s1".into(), seq: 0, name: "00000".into(), kept_index: Some(0), ..FrameRow::default() })?;
//! assert_eq!(store.frame_count("s1")?, 1);
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```
#![deny(missing_docs)]

use std::path::{Path, PathBuf};
use std::sync::{Mutex, MutexGuard};

use rusqlite::{Connection, OptionalExtension, params};

mod error;

pub use error::{Result, StoreError};

/// The database's file name inside the store folder.
pub const DB_FILE: &str = "zing3d.sqlite3";

/// The schema, one migration per version (index + 1). Never edit a released one: add another.
pub const MIGRATIONS: &[&str] = &[
    // 1: sessions, frames, chunk answers, graph versions, the change log, the latest snapshot.
    "CREATE TABLE sessions (
        id TEXT PRIMARY KEY,
        created_at TEXT NOT NULL,
        spec TEXT NOT NULL,
        state TEXT NOT NULL DEFAULT 'streaming',
        finished INTEGER NOT NULL DEFAULT 0
     );
     CREATE TABLE frames (
        session_id TEXT NOT NULL REFERENCES sessions(id),
        seq INTEGER NOT NULL,
        name TEXT NOT NULL,
        timestamp_s REAL,
        world_from_camera TEXT NOT NULL,
        kept_index INTEGER,
        color_format TEXT,
        color BLOB,
        depth_format TEXT,
        depth BLOB,
        PRIMARY KEY (session_id, seq)
     );
     CREATE INDEX frames_kept ON frames(session_id, kept_index);
     CREATE TABLE chunk_answers (
        session_id TEXT NOT NULL REFERENCES sessions(id),
        chunk_index INTEGER NOT NULL,
        answer TEXT NOT NULL,
        PRIMARY KEY (session_id, chunk_index)
     );
     CREATE TABLE versions (
        session_id TEXT NOT NULL REFERENCES sessions(id),
        version INTEGER NOT NULL,
        chunk_index INTEGER NOT NULL,
        record TEXT NOT NULL,
        PRIMARY KEY (session_id, version)
     );
     CREATE TABLE changes (
        session_id TEXT NOT NULL REFERENCES sessions(id),
        version INTEGER NOT NULL,
        ordinal INTEGER NOT NULL,
        kind TEXT NOT NULL,
        item TEXT NOT NULL,
        action TEXT NOT NULL,
        target TEXT,
        PRIMARY KEY (session_id, version, ordinal)
     );
     CREATE TABLE snapshots (
        session_id TEXT PRIMARY KEY REFERENCES sessions(id),
        version INTEGER NOT NULL,
        next_chunk INTEGER NOT NULL,
        graph TEXT NOT NULL,
        state TEXT NOT NULL
     );",
];

/// A new session.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct NewSession {
    /// Its id.
    pub id: String,
    /// When it was created, RFC 3339.
    pub created_at: String,
    /// Its settings, JSON (the service's format).
    pub spec: String,
}

/// A session's row.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct SessionRow {
    /// Its id.
    pub id: String,
    /// When it was created, RFC 3339.
    pub created_at: String,
    /// Its settings, JSON.
    pub spec: String,
    /// Its state (the service's names).
    pub state: String,
    /// Whether the client said no more frames come.
    pub finished: bool,
}

/// A frame's row. Image bytes are `None` once their chunk was applied (or for frames the stride skips,
/// or frames read from a dataset on the server's disk).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct FrameRow {
    /// The session.
    pub session_id: String,
    /// Position in the session's stream, from 0.
    pub seq: u64,
    /// The frame's name.
    pub name: String,
    /// Timestamp, seconds.
    pub timestamp_s: Option<f64>,
    /// The pose, JSON.
    pub world_from_camera: String,
    /// Position among the frames the stride keeps; `None` when skipped.
    pub kept_index: Option<u64>,
    /// How `color` is encoded.
    pub color_format: Option<String>,
    /// Colour bytes.
    pub color: Option<Vec<u8>>,
    /// How `depth` is encoded.
    pub depth_format: Option<String>,
    /// Depth bytes.
    pub depth: Option<Vec<u8>>,
}

/// One entry of the change log.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ChangeRow {
    /// The graph version that made it.
    pub version: u64,
    /// What changed: `object`, `room`, `relation`, `room_edge`, `building`.
    pub kind: String,
    /// Its id (`7`, or `3-9` for an edge).
    pub item: String,
    /// `added`, `updated`, `removed` or `merged`.
    pub action: String,
    /// For `merged`: the item it was merged into.
    pub target: Option<String>,
}

/// The engine's state after a version: what a restart resumes from.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Snapshot {
    /// The graph version.
    pub version: u64,
    /// The next chunk to apply.
    pub next_chunk: u64,
    /// The graph, JSON.
    pub graph: String,
    /// The engine's state, JSON.
    pub state: String,
}

/// A version's row.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct VersionRow {
    /// The graph version.
    pub version: u64,
    /// The chunk it applied (or recorded as failed).
    pub chunk_index: u64,
    /// What the chunk did, JSON.
    pub record: String,
}

/// What one applied (or failed) chunk commits, in one transaction.
#[derive(Debug, Clone)]
pub struct VersionCommit<'a> {
    /// The session.
    pub session_id: &'a str,
    /// The new version (one above the last).
    pub version: u64,
    /// The chunk.
    pub chunk_index: u64,
    /// Its kept-frame range, whose image bytes are dropped unless `keep_images`.
    pub kept_frames: std::ops::Range<u64>,
    /// Keep the image bytes.
    pub keep_images: bool,
    /// What the chunk did, JSON.
    pub record: &'a str,
    /// The change log entries (their `version` is overwritten with `version`).
    pub changes: &'a [ChangeRow],
    /// The new snapshot.
    pub snapshot: &'a Snapshot,
}

/// The store: one SQLite connection behind a mutex (SQLite serialises writers anyway).
#[derive(Debug)]
pub struct Store {
    path: PathBuf,
    conn: Mutex<Connection>,
    /// The store folder's lock file, held exclusively for the store's life (none in memory).
    _owner: Option<zing3d_io::OwnerLock>,
}

/// The lock file of a store folder: held by the one process that owns the store.
pub const LOCK_FILE: &str = "zing3d.lock";

fn to_i64(v: u64) -> i64 {
    i64::try_from(v).unwrap_or(i64::MAX)
}

fn to_u64(v: i64) -> u64 {
    u64::try_from(v).unwrap_or(0)
}

impl Store {
    /// Opens (or creates) the store in `dir`, migrating its schema, and holds its [`LOCK_FILE`] for
    /// the store's life: a store has one owner.
    ///
    /// # Errors
    /// [`StoreError::Locked`] when another process (or another open store) holds it;
    /// [`StoreError::Io`], [`StoreError::Sqlite`], [`StoreError::NewerSchema`].
    pub fn open(dir: &Path) -> Result<Self> {
        std::fs::create_dir_all(dir).map_err(|source| StoreError::Io { path: dir.to_path_buf(), source })?;
        let owner = Self::take_ownership(dir)?;
        let path = dir.join(DB_FILE);
        let conn = Connection::open(&path).map_err(|source| StoreError::Sqlite {
            path: path.clone(),
            action: "open",
            source,
        })?;
        Self::init(path, conn, Some(owner))
    }

    /// Locks the folder's [`LOCK_FILE`] exclusively (an advisory lock the OS drops with the process,
    /// however it ends) and writes this process's id into it; refuses when another process holds it.
    fn take_ownership(dir: &Path) -> Result<zing3d_io::OwnerLock> {
        let lock_path = dir.join(LOCK_FILE);
        zing3d_io::OwnerLock::take(&lock_path).map_err(|e| match e {
            zing3d_io::LockError::Held(holder) => StoreError::Locked { dir: dir.to_path_buf(), holder },
            zing3d_io::LockError::Io(source) => StoreError::Io { path: lock_path.clone(), source },
        })
    }

    /// An in-memory store (tests, read-only serving).
    ///
    /// # Errors
    /// [`StoreError::Sqlite`].
    pub fn open_in_memory() -> Result<Self> {
        let path = PathBuf::from(":memory:");
        let conn = Connection::open_in_memory().map_err(|source| StoreError::Sqlite {
            path: path.clone(),
            action: "open",
            source,
        })?;
        Self::init(path, conn, None)
    }

    fn init(path: PathBuf, conn: Connection, owner: Option<zing3d_io::OwnerLock>) -> Result<Self> {
        let err = |action: &'static str| {
            let path = path.clone();
            move |source| StoreError::Sqlite { path: path.clone(), action, source }
        };
        conn.busy_timeout(std::time::Duration::from_secs(10)).map_err(err("set the busy timeout"))?;
        // WAL: readers do not block the writer; FULL: a committed transaction survives a power cut.
        let _mode: String =
            conn.query_row("PRAGMA journal_mode = WAL", [], |r| r.get(0)).map_err(err("enable WAL"))?;
        conn.execute_batch("PRAGMA synchronous = FULL; PRAGMA foreign_keys = ON;")
            .map_err(err("set pragmas"))?;
        let store = Self { path, conn: Mutex::new(conn), _owner: owner };
        store.migrate()?;
        Ok(store)
    }

    fn lock(&self) -> MutexGuard<'_, Connection> {
        // A panic while holding the lock cannot leave SQLite half-written (transactions roll back).
        self.conn.lock().unwrap_or_else(std::sync::PoisonError::into_inner)
    }

    fn err(&self, action: &'static str) -> impl Fn(rusqlite::Error) -> StoreError + '_ {
        move |source| StoreError::Sqlite { path: self.path.clone(), action, source }
    }

    fn migrate(&self) -> Result<()> {
        let mut conn = self.lock();
        let found: u32 = conn
            .query_row("PRAGMA user_version", [], |r| r.get(0))
            .map_err(self.err("read the schema version"))?;
        let known = MIGRATIONS.len() as u32;
        if found > known {
            return Err(StoreError::NewerSchema { path: self.path.clone(), found, known });
        }
        for (i, sql) in MIGRATIONS.iter().enumerate().skip(found as usize) {
            let tx = conn.transaction().map_err(self.err("begin a migration"))?;
            tx.execute_batch(sql).map_err(self.err("migrate the schema"))?;
            tx.pragma_update(None, "user_version", i as u32 + 1)
                .map_err(self.err("record the schema version"))?;
            tx.commit().map_err(self.err("commit a migration"))?;
        }
        Ok(())
    }

    /// The database file.
    #[must_use]
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// The schema version of the file.
    ///
    /// # Errors
    /// [`StoreError::Sqlite`].
    pub fn schema_version(&self) -> Result<u32> {
        self.lock()
            .query_row("PRAGMA user_version", [], |r| r.get(0))
            .map_err(self.err("read the schema version"))
    }

    /// Adds a session.
    ///
    /// # Errors
    /// [`StoreError::Conflict`] when the id exists; [`StoreError::Sqlite`].
    pub fn create_session(&self, s: &NewSession) -> Result<()> {
        let conn = self.lock();
        let n = conn
            .execute(
                "INSERT OR IGNORE INTO sessions (id, created_at, spec) VALUES (?1, ?2, ?3)",
                params![s.id, s.created_at, s.spec],
            )
            .map_err(self.err("create a session"))?;
        if n == 0 {
            return Err(StoreError::Conflict(format!("session {} exists", s.id)));
        }
        Ok(())
    }

    /// Every session, oldest first.
    ///
    /// # Errors
    /// [`StoreError::Sqlite`].
    pub fn sessions(&self) -> Result<Vec<SessionRow>> {
        let conn = self.lock();
        let mut stmt = conn
            .prepare("SELECT id, created_at, spec, state, finished FROM sessions ORDER BY created_at, rowid")
            .map_err(self.err("list sessions"))?;
        let rows = stmt
            .query_map([], |r| {
                Ok(SessionRow {
                    id: r.get(0)?,
                    created_at: r.get(1)?,
                    spec: r.get(2)?,
                    state: r.get(3)?,
                    finished: r.get::<_, i64>(4)? != 0,
                })
            })
            .map_err(self.err("list sessions"))?;
        rows.collect::<std::result::Result<Vec<_>, _>>().map_err(self.err("list sessions"))
    }

    /// Deletes a session and every row it owns (frames and their images, answers, versions, changes,
    /// the snapshot), in one transaction.
    ///
    /// # Errors
    /// [`StoreError::NotFound`], [`StoreError::Sqlite`].
    pub fn delete_session(&self, id: &str) -> Result<()> {
        let mut conn = self.lock();
        let tx = conn.transaction().map_err(self.err("begin a deletion"))?;
        for table in ["changes", "versions", "chunk_answers", "snapshots", "frames"] {
            tx.execute(&format!("DELETE FROM {table} WHERE session_id = ?1"), [id])
                .map_err(self.err("delete a session's rows"))?;
        }
        let n =
            tx.execute("DELETE FROM sessions WHERE id = ?1", [id]).map_err(self.err("delete a session"))?;
        if n == 0 {
            return Err(StoreError::NotFound(format!("no session {id}")));
        }
        tx.commit().map_err(self.err("commit a deletion"))
    }

    /// Sets a session's state and whether it is finished.
    ///
    /// # Errors
    /// [`StoreError::NotFound`], [`StoreError::Sqlite`].
    pub fn set_session_state(&self, id: &str, state: &str, finished: bool) -> Result<()> {
        let n = self
            .lock()
            .execute(
                "UPDATE sessions SET state = ?2, finished = ?3 WHERE id = ?1",
                params![id, state, i64::from(finished)],
            )
            .map_err(self.err("update a session"))?;
        if n == 0 {
            return Err(StoreError::NotFound(format!("no session {id}")));
        }
        Ok(())
    }

    /// Adds a frame; durable when this returns.
    ///
    /// # Errors
    /// [`StoreError::Conflict`] when the session already has this `seq`; [`StoreError::Sqlite`].
    pub fn insert_frame(&self, f: &FrameRow) -> Result<()> {
        let conn = self.lock();
        let n = conn
            .execute(
                "INSERT OR IGNORE INTO frames (session_id, seq, name, timestamp_s, world_from_camera, kept_index,
                     color_format, color, depth_format, depth)
                 VALUES (?1, ?2, ?3, ?4, ?5, ?6, ?7, ?8, ?9, ?10)",
                params![
                    f.session_id,
                    to_i64(f.seq),
                    f.name,
                    f.timestamp_s,
                    f.world_from_camera,
                    f.kept_index.map(to_i64),
                    f.color_format,
                    f.color,
                    f.depth_format,
                    f.depth
                ],
            )
            .map_err(self.err("insert a frame"))?;
        if n == 0 {
            return Err(StoreError::Conflict(format!(
                "session {} already has frame {}",
                f.session_id, f.seq
            )));
        }
        Ok(())
    }

    /// Frames received by a session (its next `seq`).
    ///
    /// # Errors
    /// [`StoreError::Sqlite`].
    pub fn frame_count(&self, session_id: &str) -> Result<u64> {
        let n: Option<i64> = self
            .lock()
            .query_row("SELECT MAX(seq) + 1 FROM frames WHERE session_id = ?1", [session_id], |r| r.get(0))
            .map_err(self.err("count frames"))?;
        Ok(n.map_or(0, to_u64))
    }

    /// Frames the stride kept (their next `kept_index`).
    ///
    /// # Errors
    /// [`StoreError::Sqlite`].
    pub fn kept_count(&self, session_id: &str) -> Result<u64> {
        let n: Option<i64> = self
            .lock()
            .query_row("SELECT MAX(kept_index) + 1 FROM frames WHERE session_id = ?1", [session_id], |r| {
                r.get(0)
            })
            .map_err(self.err("count frames"))?;
        Ok(n.map_or(0, to_u64))
    }

    /// The `world_from_camera` (JSON, as stored) of the session's newest frame; `None` before any.
    ///
    /// # Errors
    /// [`StoreError::Sqlite`].
    pub fn last_pose(&self, session_id: &str) -> Result<Option<String>> {
        self.lock()
            .query_row(
                "SELECT world_from_camera FROM frames WHERE session_id = ?1 ORDER BY seq DESC LIMIT 1",
                [session_id],
                |r| r.get(0),
            )
            .optional()
            .map_err(self.err("read frames"))
    }

    /// The kept frames with `kept_index` in `range`, in order, with their image bytes.
    ///
    /// # Errors
    /// [`StoreError::Sqlite`].
    pub fn kept_frames(&self, session_id: &str, range: std::ops::Range<u64>) -> Result<Vec<FrameRow>> {
        let conn = self.lock();
        let mut stmt = conn
            .prepare(
                "SELECT seq, name, timestamp_s, world_from_camera, kept_index, color_format, color, depth_format,
                        depth
                 FROM frames WHERE session_id = ?1 AND kept_index >= ?2 AND kept_index < ?3 ORDER BY kept_index",
            )
            .map_err(self.err("read frames"))?;
        let rows = stmt
            .query_map(params![session_id, to_i64(range.start), to_i64(range.end)], |r| {
                Ok(FrameRow {
                    session_id: session_id.to_owned(),
                    seq: to_u64(r.get(0)?),
                    name: r.get(1)?,
                    timestamp_s: r.get(2)?,
                    world_from_camera: r.get(3)?,
                    kept_index: r.get::<_, Option<i64>>(4)?.map(to_u64),
                    color_format: r.get(5)?,
                    color: r.get(6)?,
                    depth_format: r.get(7)?,
                    depth: r.get(8)?,
                })
            })
            .map_err(self.err("read frames"))?;
        rows.collect::<std::result::Result<Vec<_>, _>>().map_err(self.err("read frames"))
    }

    /// Records a chunk's answer (JSON); durable when this returns. A second answer for the same chunk
    /// replaces the first.
    ///
    /// # Errors
    /// [`StoreError::Sqlite`].
    pub fn put_answer(&self, session_id: &str, chunk_index: u64, answer: &str) -> Result<()> {
        self.lock()
            .execute(
                "INSERT OR REPLACE INTO chunk_answers (session_id, chunk_index, answer) VALUES (?1, ?2, ?3)",
                params![session_id, to_i64(chunk_index), answer],
            )
            .map_err(self.err("store an answer"))?;
        Ok(())
    }

    /// The answers of chunks `from_chunk` and later, in chunk order.
    ///
    /// # Errors
    /// [`StoreError::Sqlite`].
    pub fn answers_from(&self, session_id: &str, from_chunk: u64) -> Result<Vec<(u64, String)>> {
        let conn = self.lock();
        let mut stmt = conn
            .prepare(
                "SELECT chunk_index, answer FROM chunk_answers WHERE session_id = ?1 AND chunk_index >= ?2
                 ORDER BY chunk_index",
            )
            .map_err(self.err("read answers"))?;
        let rows = stmt
            .query_map(params![session_id, to_i64(from_chunk)], |r| Ok((to_u64(r.get(0)?), r.get(1)?)))
            .map_err(self.err("read answers"))?;
        rows.collect::<std::result::Result<Vec<_>, _>>().map_err(self.err("read answers"))
    }

    /// Commits a chunk's version: its record, its change log, the new snapshot, and the release of its
    /// images, in one transaction.
    ///
    /// # Errors
    /// [`StoreError::Conflict`] when `version` is not one above the last; [`StoreError::Sqlite`].
    pub fn commit_version(&self, c: &VersionCommit<'_>) -> Result<()> {
        let mut conn = self.lock();
        let tx = conn.transaction().map_err(self.err("begin a version"))?;
        let last: Option<i64> = tx
            .query_row("SELECT MAX(version) FROM versions WHERE session_id = ?1", [c.session_id], |r| {
                r.get(0)
            })
            .map_err(self.err("read the last version"))?;
        let expected = last.map_or(1, |v| to_u64(v) + 1);
        if c.version != expected {
            return Err(StoreError::Conflict(format!(
                "session {}: version {} committed, {expected} expected",
                c.session_id, c.version
            )));
        }
        tx.execute(
            "INSERT INTO versions (session_id, version, chunk_index, record) VALUES (?1, ?2, ?3, ?4)",
            params![c.session_id, to_i64(c.version), to_i64(c.chunk_index), c.record],
        )
        .map_err(self.err("record a version"))?;
        for (ordinal, ch) in c.changes.iter().enumerate() {
            tx.execute(
                "INSERT INTO changes (session_id, version, ordinal, kind, item, action, target)
                 VALUES (?1, ?2, ?3, ?4, ?5, ?6, ?7)",
                params![
                    c.session_id,
                    to_i64(c.version),
                    ordinal as i64,
                    ch.kind,
                    ch.item,
                    ch.action,
                    ch.target
                ],
            )
            .map_err(self.err("record a change"))?;
        }
        let s = c.snapshot;
        tx.execute(
            "INSERT OR REPLACE INTO snapshots (session_id, version, next_chunk, graph, state)
             VALUES (?1, ?2, ?3, ?4, ?5)",
            params![c.session_id, to_i64(s.version), to_i64(s.next_chunk), s.graph, s.state],
        )
        .map_err(self.err("write the snapshot"))?;
        if !c.keep_images {
            tx.execute(
                "UPDATE frames SET color = NULL, depth = NULL
                 WHERE session_id = ?1 AND kept_index >= ?2 AND kept_index < ?3",
                params![c.session_id, to_i64(c.kept_frames.start), to_i64(c.kept_frames.end)],
            )
            .map_err(self.err("release images"))?;
        }
        tx.execute(
            "DELETE FROM chunk_answers WHERE session_id = ?1 AND chunk_index = ?2",
            params![c.session_id, to_i64(c.chunk_index)],
        )
        .map_err(self.err("release an answer"))?;
        tx.commit().map_err(self.err("commit a version"))
    }

    /// The latest snapshot of a session, if a chunk was applied.
    ///
    /// # Errors
    /// [`StoreError::Sqlite`].
    pub fn snapshot(&self, session_id: &str) -> Result<Option<Snapshot>> {
        self.lock()
            .query_row(
                "SELECT version, next_chunk, graph, state FROM snapshots WHERE session_id = ?1",
                [session_id],
                |r| {
                    Ok(Snapshot {
                        version: to_u64(r.get(0)?),
                        next_chunk: to_u64(r.get(1)?),
                        graph: r.get(2)?,
                        state: r.get(3)?,
                    })
                },
            )
            .optional()
            .map_err(self.err("read the snapshot"))
    }

    /// The change log after version `since`, in order.
    ///
    /// # Errors
    /// [`StoreError::Sqlite`].
    pub fn changes_since(&self, session_id: &str, since: u64) -> Result<Vec<ChangeRow>> {
        let conn = self.lock();
        let mut stmt = conn
            .prepare(
                "SELECT version, kind, item, action, target FROM changes WHERE session_id = ?1 AND version > ?2
                 ORDER BY version, ordinal",
            )
            .map_err(self.err("read changes"))?;
        let rows = stmt
            .query_map(params![session_id, to_i64(since)], |r| {
                Ok(ChangeRow {
                    version: to_u64(r.get(0)?),
                    kind: r.get(1)?,
                    item: r.get(2)?,
                    action: r.get(3)?,
                    target: r.get(4)?,
                })
            })
            .map_err(self.err("read changes"))?;
        rows.collect::<std::result::Result<Vec<_>, _>>().map_err(self.err("read changes"))
    }

    /// A session's versions, in order.
    ///
    /// # Errors
    /// [`StoreError::Sqlite`].
    pub fn versions(&self, session_id: &str) -> Result<Vec<VersionRow>> {
        let conn = self.lock();
        let mut stmt = conn
            .prepare(
                "SELECT version, chunk_index, record FROM versions WHERE session_id = ?1 ORDER BY version",
            )
            .map_err(self.err("read versions"))?;
        let rows = stmt
            .query_map([session_id], |r| {
                Ok(VersionRow {
                    version: to_u64(r.get(0)?),
                    chunk_index: to_u64(r.get(1)?),
                    record: r.get(2)?,
                })
            })
            .map_err(self.err("read versions"))?;
        rows.collect::<std::result::Result<Vec<_>, _>>().map_err(self.err("read versions"))
    }
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    use super::*;

    fn session(store: &Store, id: &str) {
        store
            .create_session(&NewSession {
                id: id.into(),
                created_at: "2026-12-17T00:00:00Z".into(),
                spec: "{}".into(),
            })
            .unwrap();
    }

    fn frame(id: &str, seq: u64, kept: Option<u64>) -> FrameRow {
        FrameRow {
            session_id: id.into(),
            seq,
            name: format!("{seq:05}"),
            world_from_camera: "[]".into(),
            kept_index: kept,
            color_format: Some("image".into()),
            color: Some(vec![1, 2, 3]),
            depth_format: Some("f32".into()),
            depth: Some(vec![0; 8]),
            ..FrameRow::default()
        }
    }

    #[test]
    fn a_new_store_has_the_latest_schema_and_reopens_without_migrating_again() {
        let dir = tempfile::tempdir().unwrap();
        let store = Store::open(dir.path()).unwrap();
        assert_eq!(store.schema_version().unwrap(), MIGRATIONS.len() as u32);
        session(&store, "a");
        drop(store);
        let store = Store::open(dir.path()).unwrap();
        assert_eq!(store.sessions().unwrap().len(), 1);
    }

    #[test]
    fn a_second_owner_of_one_store_is_refused_until_the_first_is_gone() {
        // Issue 22, item 1: a second `zing3d serve` on one store resumed its sessions beside the first.
        let dir = tempfile::tempdir().unwrap();
        let first = Store::open(dir.path()).unwrap();
        session(&first, "a");
        let e = Store::open(dir.path()).unwrap_err();
        assert!(
            matches!(&e, StoreError::Locked { holder, .. } if *holder == std::process::id().to_string()),
            "{e}"
        );
        assert!(e.to_string().contains("one owner") && e.to_string().contains("--store"), "{e}");
        drop(first);
        let again = Store::open(dir.path()).unwrap();
        assert_eq!(again.sessions().unwrap().len(), 1);
    }

    #[test]
    fn a_store_of_a_newer_schema_is_refused() {
        let dir = tempfile::tempdir().unwrap();
        drop(Store::open(dir.path()).unwrap());
        let conn = Connection::open(dir.path().join(DB_FILE)).unwrap();
        conn.pragma_update(None, "user_version", 99).unwrap();
        drop(conn);
        let e = Store::open(dir.path()).unwrap_err();
        assert!(matches!(e, StoreError::NewerSchema { found: 99, .. }), "{e}");
    }

    #[test]
    fn frames_are_counted_kept_and_refused_twice() {
        let store = Store::open_in_memory().unwrap();
        session(&store, "a");
        store.insert_frame(&frame("a", 0, Some(0))).unwrap();
        store.insert_frame(&frame("a", 1, None)).unwrap();
        store.insert_frame(&frame("a", 2, Some(1))).unwrap();
        assert!(matches!(store.insert_frame(&frame("a", 2, Some(1))), Err(StoreError::Conflict(_))));
        assert_eq!(store.frame_count("a").unwrap(), 3);
        assert_eq!(store.kept_count("a").unwrap(), 2);
        let kept = store.kept_frames("a", 0..2).unwrap();
        assert_eq!(kept.iter().map(|f| f.seq).collect::<Vec<_>>(), vec![0, 2]);
        assert_eq!(kept[1].color.as_deref(), Some(&[1u8, 2, 3][..]));
        // A frame of an unknown session breaks the foreign key.
        assert!(store.insert_frame(&frame("nobody", 0, Some(0))).is_err());
    }

    #[test]
    fn a_version_commits_changes_snapshot_and_releases_images_and_answer() {
        let store = Store::open_in_memory().unwrap();
        session(&store, "a");
        for i in 0..3 {
            store.insert_frame(&frame("a", i, Some(i))).unwrap();
        }
        store.put_answer("a", 0, "{\"x\":1}").unwrap();
        store.put_answer("a", 1, "{\"x\":2}").unwrap();
        let snapshot = Snapshot { version: 1, next_chunk: 1, graph: "{}".into(), state: "{}".into() };
        let changes = vec![ChangeRow {
            version: 0,
            kind: "object".into(),
            item: "0".into(),
            action: "added".into(),
            target: None,
        }];
        let commit = VersionCommit {
            session_id: "a",
            version: 1,
            chunk_index: 0,
            kept_frames: 0..2,
            keep_images: false,
            record: "{}",
            changes: &changes,
            snapshot: &snapshot,
        };
        store.commit_version(&commit).unwrap();
        // The same version again is out of order.
        assert!(matches!(store.commit_version(&commit), Err(StoreError::Conflict(_))));
        let kept = store.kept_frames("a", 0..3).unwrap();
        assert!(kept[0].color.is_none() && kept[1].depth.is_none());
        assert!(kept[2].color.is_some(), "frames of later chunks keep their images");
        assert_eq!(store.answers_from("a", 0).unwrap(), vec![(1, "{\"x\":2}".to_string())]);
        assert_eq!(store.snapshot("a").unwrap(), Some(snapshot));
        let log = store.changes_since("a", 0).unwrap();
        assert_eq!(log.len(), 1);
        assert_eq!(log[0].version, 1);
        assert!(store.changes_since("a", 1).unwrap().is_empty());
        assert_eq!(store.versions("a").unwrap().len(), 1);
    }

    #[test]
    fn a_deleted_session_leaves_no_row_behind_and_others_keep_theirs() {
        let store = Store::open_in_memory().unwrap();
        session(&store, "a");
        session(&store, "b");
        for id in ["a", "b"] {
            store.insert_frame(&frame(id, 0, Some(0))).unwrap();
            store.put_answer(id, 0, "{}").unwrap();
        }
        store.delete_session("a").unwrap();
        let ids: Vec<_> = store.sessions().unwrap().into_iter().map(|r| r.id).collect();
        assert_eq!(ids, ["b"]);
        assert_eq!(store.frame_count("a").unwrap(), 0);
        assert!(store.answers_from("a", 0).unwrap().is_empty());
        assert_eq!(store.frame_count("b").unwrap(), 1);
        assert_eq!(store.answers_from("b", 0).unwrap().len(), 1);
        assert!(matches!(store.delete_session("a"), Err(StoreError::NotFound(_))));
        // The id can be used again.
        session(&store, "a");
    }

    #[test]
    fn committed_rows_survive_reopening() {
        let dir = tempfile::tempdir().unwrap();
        {
            let store = Store::open(dir.path()).unwrap();
            session(&store, "a");
            store.insert_frame(&frame("a", 0, Some(0))).unwrap();
            store.set_session_state("a", "finishing", true).unwrap();
        }
        let store = Store::open(dir.path()).unwrap();
        let s = &store.sessions().unwrap()[0];
        assert_eq!((s.state.as_str(), s.finished), ("finishing", true));
        assert_eq!(store.frame_count("a").unwrap(), 1);
        assert!(matches!(store.set_session_state("b", "x", false), Err(StoreError::NotFound(_))));
    }
}
