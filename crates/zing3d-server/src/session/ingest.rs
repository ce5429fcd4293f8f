//! Frames into chunks: a posted frame's row is written (the reply waits for it), the stride keeps every
//! n-th frame, and every chunk the kept frames fill (or the last, partial one once the session is
//! finished) goes to the VLM workers. A dataset session's reader feeds its frames the same way.

use std::sync::Arc;
use std::sync::atomic::Ordering;

use zing3d_store::FrameRow;

use super::{Job, Session, SessionState, lock};
use crate::body::{FrameReply, SessionSummary};
use crate::error::ApiError;
use crate::frames::IncomingFrame;

/// Counters of the frames a session took.
#[derive(Debug, Default)]
pub(super) struct Ingest {
    /// Frames received (the next `seq`).
    pub next_seq: u64,
    /// Frames the stride kept.
    pub kept: u64,
    /// Chunks handed to the workers.
    pub dispatched: u64,
    /// No more frames come.
    pub finished: bool,
    /// The newest frame's camera position, world frame (the translation of its `world_from_camera`);
    /// `None` before any frame with a pose.
    pub camera_in_world: Option<[f64; 3]>,
}

/// The camera position of a stored pose (`world_from_camera`, a 4x4 row-major array or 16 numbers);
/// `None` for a frame without one (`null`) or a pose that cannot be read.
pub(super) fn camera_position(pose_json: &str) -> Option<[f64; 3]> {
    let m = crate::frames::parse_pose(pose_json).ok()?;
    Some([m[3], m[7], m[11]])
}

impl Session {
    /// Takes one frame: writes its row, then dispatches the chunk it completes. Returns the reply.
    pub(crate) fn ingest(&self, frame: IncomingFrame) -> Result<FrameReply, ApiError> {
        let live = self.live()?;
        if self.state() != SessionState::Streaming {
            return Err(ApiError::conflict(format!(
                "session {} is {}: it takes no more frames",
                self.id,
                self.state().name()
            )));
        }
        if live.dataset.is_some() {
            return Err(ApiError::conflict(
                "this session reads a dataset on the server; it takes no posted frames",
            ));
        }
        let reply = {
            let mut ingest = lock(&live.ingest);
            if self.is_deleted() {
                return Err(ApiError::not_found(format!("session {} was deleted", self.id)));
            }
            if ingest.finished {
                return Err(ApiError::conflict(format!(
                    "session {} is finished: it takes no more frames",
                    self.id
                )));
            }
            let seq = ingest.next_seq;
            if let Some(s) = frame.seq {
                if s < seq {
                    // A client retrying a frame whose reply it lost: already durable.
                    return Ok(FrameReply::Duplicate { seq: s, duplicate: true, durable: true });
                }
                if s > seq {
                    return Err(ApiError::conflict(format!(
                        "frame seq {s} out of order: the session expects {seq}"
                    )));
                }
            }
            let keep = seq % self.spec.stride as u64 == 0;
            let kept_index = keep.then_some(ingest.kept);
            let row = FrameRow {
                session_id: self.id.clone(),
                seq,
                name: frame.name.unwrap_or_else(|| format!("{seq:05}")),
                timestamp_s: frame.timestamp_s,
                world_from_camera: frame.pose_json,
                kept_index,
                color_format: keep.then_some(frame.color_format),
                color: keep.then_some(frame.color),
                depth_format: keep.then(|| frame.depth_format.name()),
                depth: keep.then_some(frame.depth),
            };
            live.store.insert_frame(&row)?;
            ingest.next_seq += 1;
            ingest.camera_in_world = camera_position(&row.world_from_camera);
            if keep {
                ingest.kept += 1;
                self.metrics.frames_kept.fetch_add(1, Ordering::Relaxed);
            }
            self.metrics.frames_received.fetch_add(1, Ordering::Relaxed);
            FrameReply::Stored {
                seq,
                name: row.name,
                kept: keep,
                chunk: kept_index.map(|k| k / self.spec.chunk_size as u64),
                durable: true,
            }
        };
        self.dispatch_ready();
        self.broadcast_progress();
        Ok(reply)
    }

    /// No more frames: the last partial chunk is mapped too.
    pub(crate) fn finish(&self) -> Result<SessionSummary, ApiError> {
        let live = self.live()?;
        // The guard must be gone before `summary` locks the counters again (a repeated finish).
        let already = std::mem::replace(&mut lock(&live.ingest).finished, true);
        if already {
            return Ok(self.summary());
        }
        if self.state() == SessionState::Streaming {
            self.set_state(SessionState::Finishing);
        }
        self.dispatch_ready();
        self.finish_if_done();
        Ok(self.summary())
    }

    /// Hands every chunk that is complete (or partial, once finished) to the workers.
    pub(super) fn dispatch_ready(&self) {
        let Some(live) = &self.live else { return };
        let mut ingest = lock(&live.ingest);
        let size = self.spec.chunk_size as u64;
        loop {
            let c = ingest.dispatched;
            let full = (c + 1) * size <= ingest.kept;
            let partial = ingest.finished && c * size < ingest.kept;
            if !(full || partial) {
                break;
            }
            let sent = lock(&live.jobs).as_ref().is_some_and(|tx| tx.send(Job::Chunk(c)).is_ok());
            if !sent {
                break;
            }
            ingest.dispatched += 1;
            self.metrics.queue_depth.fetch_add(1, Ordering::Relaxed);
        }
    }

    /// Marks the session done once it is finished and every chunk was applied; the workers then end.
    pub(super) fn finish_if_done(&self) {
        let Some(live) = &self.live else { return };
        let (finished, total) = {
            let i = lock(&live.ingest);
            (i.finished, i.kept.div_ceil(self.spec.chunk_size as u64))
        };
        let (applied_all, retrying) = {
            let p = lock(&live.progress);
            (p.next_apply >= total, !p.retrying.is_empty())
        };
        if finished
            && applied_all
            && !retrying
            && matches!(self.state(), SessionState::Streaming | SessionState::Finishing)
        {
            self.set_state(SessionState::Done);
            // No more chunks: the workers end.
            lock(&live.jobs).take();
        }
    }

    /// Reads a dataset session's frames into the store, paced by `rate_hz`, then finishes it.
    pub(super) fn feed_dataset(self: Arc<Self>) {
        let Some(live) = &self.live else { return };
        let Some(dataset) = live.dataset.clone() else { return };
        let period =
            self.spec.rate_hz.filter(|r| *r > 0.0).map(|r| std::time::Duration::from_secs_f64(1.0 / r));
        let start = lock(&live.ingest).next_seq;
        for i in usize::try_from(start).unwrap_or(usize::MAX)..dataset.len() {
            if self.state() != SessionState::Streaming || self.is_deleted() || self.is_stopping() {
                return;
            }
            let t = std::time::Instant::now();
            let e = &dataset.entries()[i];
            let pose: Option<Vec<[f64; 4]>> = e.pose.as_ref().ok().map(|p| {
                let m = p.to_homogeneous();
                (0..4).map(|r| [m[(r, 0)], m[(r, 1)], m[(r, 2)], m[(r, 3)]]).collect()
            });
            let row = FrameRow {
                session_id: self.id.clone(),
                seq: i as u64,
                name: e.name.clone(),
                timestamp_s: e.timestamp_s,
                world_from_camera: serde_json::to_string(&pose).unwrap_or_else(|_| "null".into()),
                kept_index: Some(i as u64),
                ..FrameRow::default()
            };
            {
                let mut ingest = lock(&live.ingest);
                if self.is_deleted() {
                    return;
                }
                if let Err(err) = live.store.insert_frame(&row) {
                    tracing::error!(session = %self.id, "cannot record a dataset frame: {err}");
                    drop(ingest);
                    lock(&live.progress).failures.push(format!("frame {i}: cannot record it: {err}"));
                    self.set_state(SessionState::Failed);
                    return;
                }
                ingest.next_seq += 1;
                ingest.kept += 1;
                ingest.camera_in_world = camera_position(&row.world_from_camera).or(ingest.camera_in_world);
            }
            self.metrics.frames_received.fetch_add(1, Ordering::Relaxed);
            self.metrics.frames_kept.fetch_add(1, Ordering::Relaxed);
            self.dispatch_ready();
            self.broadcast_progress();
            if let Some(p) = period {
                std::thread::sleep(p.saturating_sub(t.elapsed()));
            }
        }
        if let Err(e) = self.finish() {
            tracing::error!(session = %self.id, "cannot finish: {e}");
        }
    }
}
