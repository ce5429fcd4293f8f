//! Applying chunks in order: each outcome waits for the chunks before it, then the engine applies the
//! answer, and the graph's changes, the chunk record, the engine snapshot and the release of the
//! chunk's images commit as one version. The change log in memory answers `changes` and the events'
//! catch-up without touching the store.

use std::collections::{BTreeMap, BTreeSet};
use std::sync::Arc;
use std::sync::atomic::Ordering;

use zing3d_graph::SaveOptions;
use zing3d_mapping::Mapper;
use zing3d_store::{ChangeRow, Snapshot, VersionCommit};

use super::worker::Ready;
use super::{Event, Live, Published, Session, SessionState, lock};
use crate::body::{ChangeEvent, ChangesBody, EventOrigin};
use crate::changes::{compose, net_body, rows_from};
use crate::error::{ApiError, Result, ServerError};

/// The engine and the order of application.
pub(super) struct Engine {
    pub mapper: Mapper,
    /// The next chunk to apply.
    pub next_apply: u64,
    /// Chunks waiting for earlier ones.
    pub ready: BTreeMap<u64, Ready>,
    pub version: u64,
}

/// The change log in memory.
#[derive(Debug, Default)]
pub(super) struct Log {
    pub rows: Vec<ChangeRow>,
    /// (version, chunk) per version, in order.
    pub versions: Vec<(u64, u64)>,
}

/// What readers of the summary need, apart from the engine so that they never wait for a chunk being
/// applied.
#[derive(Debug, Default)]
pub(super) struct Progress {
    pub next_apply: u64,
    /// Chunks applied (a retried chunk counts once, where its answer was applied).
    pub chunks_applied: u64,
    /// Chunks whose latest try failed, with the reason: their images are kept to try them again.
    pub failed_chunks: BTreeMap<u64, String>,
    /// Failed chunks handed to the workers to try again.
    pub retrying: BTreeSet<u64>,
    /// Why the session stopped (the engine or the store failed, a frame could not be recorded).
    pub failures: Vec<String>,
}

impl Progress {
    /// Every failure for the summary: the failed chunks in order, then the session's own.
    pub fn failure_lines(&self) -> Vec<String> {
        let chunks = self.failed_chunks.iter().map(|(ci, reason)| format!("chunk {ci}: {reason}"));
        chunks.chain(self.failures.iter().cloned()).collect()
    }
}

/// How a chunk's version is applied.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Turn {
    /// In chunk order: the next chunk to apply moves on.
    InOrder,
    /// A failed chunk tried again, applied when its answer came.
    Retry,
}

impl Session {
    /// Applies ready chunks in order.
    pub(super) fn deliver(&self, ci: u64, ready: Ready) {
        let Some(live) = &self.live else { return };
        let mut engine = lock(&live.engine);
        if self.is_deleted() {
            return;
        }
        engine.ready.insert(ci, ready);
        loop {
            if self.is_deleted() {
                return;
            }
            let next = engine.next_apply;
            let Some(r) = engine.ready.remove(&next) else { break };
            self.metrics.queue_depth.fetch_sub(1, Ordering::Relaxed);
            if let Err(e) = self.apply(live, &mut engine, next, r, Turn::InOrder) {
                self.stop_on(live, engine, next, &e);
                return;
            }
        }
        drop(engine);
        self.finish_if_done();
    }

    /// Applies a failed chunk tried again, when its answer comes: a version of its own (the chunks
    /// applied since stay as they are). A try that fails again makes no version; the chunk stays
    /// failed with the new reason.
    pub(super) fn deliver_retry(&self, ci: u64, ready: Ready) {
        let Some(live) = &self.live else { return };
        let mut engine = lock(&live.engine);
        if self.is_deleted() {
            return;
        }
        let outcome = match &ready.outcome.failed {
            Some(reason) if ready.outcome.graph.is_none() => {
                tracing::warn!(session = %self.id, chunk = ci, "the retried chunk failed again: {reason}");
                lock(&live.progress).failed_chunks.insert(ci, reason.clone());
                Ok(())
            }
            _ => self.apply(live, &mut engine, ci, ready, Turn::Retry),
        };
        lock(&live.progress).retrying.remove(&ci);
        if let Err(e) = outcome {
            self.stop_on(live, engine, ci, &e);
            return;
        }
        drop(engine);
        self.broadcast_progress();
        self.finish_if_done();
    }

    /// The engine or the store failed applying chunk `ci`: the session stops (`failed`, with the
    /// reason), and nothing more is mapped.
    fn stop_on(&self, live: &Live, mut engine: std::sync::MutexGuard<'_, Engine>, ci: u64, e: &ServerError) {
        tracing::error!(session = %self.id, chunk = ci, "the session stopped: {e}");
        lock(&live.progress).failures.push(format!("chunk {ci}: {e}"));
        engine.ready.clear();
        drop(engine);
        self.set_state(SessionState::Failed);
        lock(&live.jobs).take();
    }

    /// Applies one chunk and commits its version; an error stops the session (the engine failed, or the
    /// store).
    fn apply(&self, live: &Live, engine: &mut Engine, ci: u64, ready: Ready, turn: Turn) -> Result<()> {
        let Ready { frames, warnings, outcome } = ready;
        let answer = match (&outcome.graph, &outcome.failed) {
            (Some(answer), _) => Ok(&answer.0),
            (None, failed) => Err(failed.clone().unwrap_or_else(|| "the chunk has no answer".into())),
        };
        let chunk_index = usize::try_from(ci).unwrap_or(usize::MAX);
        let mut record = zing3d_pipeline::apply_chunk(
            &mut engine.mapper,
            chunk_index,
            &frames,
            answer,
            &outcome.calls,
            0.0,
            warnings,
        )?;
        record.frames_sent.clone_from(&outcome.frames_sent);
        let changes = engine.mapper.graph_mut().drain_changes();
        let rows = rows_from(&changes);
        let version = engine.version + 1;
        let next_apply = match turn {
            Turn::InOrder => ci + 1,
            Turn::Retry => engine.next_apply,
        };
        let snapshot = Snapshot {
            version,
            next_chunk: next_apply,
            graph: engine
                .mapper
                .graph()
                .to_json_string(&SaveOptions { include_clouds: true, pretty: false })
                .map_err(ServerError::graph("saving the snapshot"))?,
            state: serde_json::to_string(engine.mapper.state())
                .map_err(ServerError::json("encoding the engine state"))?,
        };
        let record_text =
            serde_json::to_string(&record).map_err(ServerError::json("encoding the chunk record"))?;
        let size = self.spec.chunk_size as u64;
        live.store.commit_version(&VersionCommit {
            session_id: &self.id,
            version,
            chunk_index: ci,
            kept_frames: ci * size..(ci + 1) * size,
            // A failed chunk keeps its images, to be tried again.
            keep_images: self.spec.keep_images || record.failed.is_some(),
            record: &record_text,
            changes: &rows,
            snapshot: &snapshot,
        })?;
        engine.version = version;
        engine.next_apply = next_apply;
        {
            let mut log = live.log.write().unwrap_or_else(std::sync::PoisonError::into_inner);
            log.rows.extend(rows.iter().cloned().map(|mut r| {
                r.version = version;
                r
            }));
            log.versions.push((version, ci));
        }
        self.count_chunk(live, ci, next_apply, record.failed.as_deref());
        let published = Arc::new(Published::new(version, engine.mapper.graph().clone())?);
        *self.published.write().unwrap_or_else(std::sync::PoisonError::into_inner) = Arc::clone(&published);
        let event = ChangeEvent {
            version,
            chunk: ci,
            origin: EventOrigin::Live { failed: record.failed },
            change: net_body(&compose(&rows), &published.items),
        };
        let _ = self.events.send(Event::Change(version, Arc::new(event)));
        Ok(())
    }

    /// Counts an applied (or failed) chunk for the summary and the metrics.
    fn count_chunk(&self, live: &Live, ci: u64, next_apply: u64, failed: Option<&str>) {
        let mut p = lock(&live.progress);
        p.next_apply = next_apply;
        match failed {
            Some(reason) => {
                p.failed_chunks.insert(ci, reason.to_owned());
                self.metrics.chunks_failed.fetch_add(1, Ordering::Relaxed);
                tracing::warn!(session = %self.id, chunk = ci, "chunk failed: {reason}");
            }
            None => {
                p.chunks_applied += 1;
                if p.failed_chunks.remove(&ci).is_some() {
                    tracing::info!(session = %self.id, chunk = ci, "the retried chunk was applied");
                }
                self.metrics.chunks_applied.fetch_add(1, Ordering::Relaxed);
            }
        }
    }

    /// The change since `since` (a version), with the items as they are now.
    pub fn changes_since(&self, since: u64) -> Result<ChangesBody, ApiError> {
        let p = self.published();
        if since > p.version {
            return Err(ApiError::bad_request(format!(
                "since={since} is after the current version {}",
                p.version
            )));
        }
        let net = match &self.live {
            Some(live) => {
                let log = live.log.read().unwrap_or_else(std::sync::PoisonError::into_inner);
                compose(log.rows.iter().filter(|r| r.version > since && r.version <= p.version))
            }
            None => zing3d_graph::GraphChanges::default(),
        };
        Ok(ChangesBody { since, version: p.version, change: net_body(&net, &p.items) })
    }

    /// One event per version in `(since, upto]`, from the log, with the items as they are now (for a
    /// subscriber that connected late or fell behind).
    pub fn change_events(&self, since: u64, upto: u64) -> Vec<ChangeEvent> {
        let Some(live) = &self.live else { return Vec::new() };
        let p = self.published();
        let log = live.log.read().unwrap_or_else(std::sync::PoisonError::into_inner);
        log.versions
            .iter()
            .filter(|(v, _)| *v > since && *v <= upto)
            .map(|&(version, chunk)| {
                let mine = log.rows.iter().filter(|r| r.version == version);
                ChangeEvent {
                    version,
                    chunk,
                    origin: EventOrigin::Replayed { replayed: true },
                    change: net_body(&compose(mine), &p.items),
                }
            })
            .collect()
    }
}
