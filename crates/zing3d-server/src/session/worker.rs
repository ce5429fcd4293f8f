//! The VLM workers: each takes chunk indices, reads the chunk's frames back (from the store's bytes or
//! the dataset), and gets its outcome: the stored answer, or a VLM call whose answer is stored before it
//! is applied. Outcomes go to [`Session::deliver`], which applies them in chunk order.

use std::sync::{Arc, Mutex, mpsc};

use zing3d_datasets::Frame;
use zing3d_vlm::VlmRunner;

use super::{Job, Live, Session, SessionState, Source, lock};
use crate::error::{ApiError, Result, ServerError};
use crate::frames::decode_row;
use crate::stored::{StoredGraph, StoredOutcome};

/// A chunk whose outcome is known, waiting for its turn.
pub(super) struct Ready {
    pub frames: Vec<Frame>,
    pub warnings: Vec<String>,
    pub outcome: StoredOutcome,
}

impl Ready {
    fn failed(reason: impl Into<String>) -> Self {
        Self { frames: Vec::new(), warnings: Vec::new(), outcome: StoredOutcome::failed(reason) }
    }
}

impl Session {
    /// A VLM worker: takes chunk indices until the session ends.
    pub(super) fn worker(self: &Arc<Self>, rx: &Mutex<mpsc::Receiver<Job>>) {
        loop {
            let next = lock(rx).recv();
            let Ok(job) = next else { return };
            if self.state() == SessionState::Failed || self.is_deleted() || self.is_stopping() {
                continue;
            }
            match job {
                Job::Chunk(ci) => {
                    let ready = self.prepare_chunk(ci);
                    self.deliver(ci, ready);
                }
                Job::Retry(ci) => {
                    let ready = self.prepare_chunk(ci);
                    self.deliver_retry(ci, ready);
                }
            }
        }
    }

    /// Starts `concurrency` VLM workers on a new job queue, which becomes the session's.
    pub(super) fn spawn_workers(self: &Arc<Self>, live: &Live) -> Result<()> {
        let (tx, rx) = mpsc::channel::<Job>();
        let rx = Arc::new(Mutex::new(rx));
        for w in 0..self.spec.concurrency.max(1) {
            let s = Arc::clone(self);
            let rx = Arc::clone(&rx);
            std::thread::Builder::new()
                .name(format!("zing3d-session-{w}"))
                .spawn(move || s.worker(&rx))
                .map_err(|source| ServerError::Thread { what: "a VLM worker", source })?;
        }
        *lock(&live.jobs) = Some(tx);
        Ok(())
    }

    /// Tries every failed chunk again (their images were kept): each is applied as a version of its
    /// own when its answer comes. Returns the chunks handed to the workers (none already being tried).
    pub(crate) fn retry_failed(self: &Arc<Self>) -> Result<Vec<u64>, ApiError> {
        let live = self.live()?;
        match self.state() {
            SessionState::Failed => {
                return Err(ApiError::conflict(format!(
                    "session {} stopped (see its failures): its chunks are not tried again",
                    self.id
                )));
            }
            SessionState::ReadOnly => {
                return Err(ApiError::conflict("this session serves a graph read-only"));
            }
            SessionState::Streaming | SessionState::Finishing | SessionState::Done => {}
        }
        let due: Vec<u64> = {
            let p = lock(&live.progress);
            p.failed_chunks.keys().filter(|ci| !p.retrying.contains(ci)).copied().collect()
        };
        if due.is_empty() {
            return Ok(due);
        }
        if self.is_stopping() {
            return Err(ApiError::unavailable("the server is stopping"));
        }
        if lock(&live.jobs).is_none() {
            // A session that is done let its workers go: new ones take the retries.
            self.spawn_workers(live).map_err(|e| ApiError::unavailable(e.to_string()))?;
        }
        let mut sent = Vec::new();
        for ci in due {
            // Marked before it is sent: a worker may be done with it before this goes on.
            lock(&live.progress).retrying.insert(ci);
            let ok = lock(&live.jobs).as_ref().is_some_and(|tx| tx.send(Job::Retry(ci)).is_ok());
            if !ok {
                lock(&live.progress).retrying.remove(&ci);
                break;
            }
            sent.push(ci);
        }
        if self.state() == SessionState::Done && !sent.is_empty() {
            self.set_state(SessionState::Finishing);
        } else {
            self.broadcast_progress();
        }
        tracing::info!(session = %self.id, chunks = ?sent, "trying failed chunks again");
        Ok(sent)
    }

    /// Reads a chunk's frames and gets its outcome: the stored answer, or a VLM call whose answer is
    /// stored before it is applied.
    fn prepare_chunk(&self, ci: u64) -> Ready {
        let Some(live) = &self.live else { return Ready::failed("no engine") };
        let size = self.spec.chunk_size as u64;
        let (frames, warnings) = match self.load_frames(live, ci * size..(ci + 1) * size) {
            Ok(f) => f,
            Err(e) => return Ready::failed(e.to_string()),
        };
        let stored = live
            .store
            .answers_from(&self.id, ci)
            .ok()
            .and_then(|a| a.into_iter().find(|(c, _)| *c == ci))
            .and_then(|(_, text)| {
                serde_json::from_str::<StoredOutcome>(&text)
                    .map_err(|e| {
                        tracing::warn!(
                            session = %self.id,
                            chunk = ci,
                            "the stored answer does not read ({e}): asking the VLM again"
                        );
                    })
                    .ok()
            });
        if let Some(outcome) = stored {
            return Ready { frames, warnings, outcome };
        }
        if frames.is_empty() {
            return Ready {
                frames,
                warnings,
                outcome: StoredOutcome::failed("no frame of the chunk could be read"),
            };
        }
        let outcome = match self.ask_vlm(live, ci, &frames) {
            Ok(outcome) => outcome,
            Err(e) => StoredOutcome::failed(format!("the VLM cannot start: {e}")),
        };
        Ready { frames, warnings, outcome: self.store_answer(live, ci, outcome) }
    }

    /// One VLM call for the chunk (with the runner's retries).
    fn ask_vlm<'a>(&self, live: &'a Live, ci: u64, frames: &[Frame]) -> Result<StoredOutcome, &'a str> {
        let runner = live
            .runner
            .get_or_init(|| {
                let backend = (live.backend)()?;
                VlmRunner::with_backend(backend, &live.vlm).map(Arc::new).map_err(|e| e.to_string())
            })
            .as_ref()
            .map_err(String::as_str)?;
        // The frames sent (all, or the budget chosen by coverage); the answer is spread onto the
        // others, and stored spread, so that a restart replays what was applied.
        let budget = self.spec.frames_per_call.unwrap_or(zing3d_pipeline::FramesPerCall::All);
        let sent =
            zing3d_pipeline::select_frames(frames, budget, &zing3d_pipeline::FrameSelectConfig::default());
        let index = usize::try_from(ci).unwrap_or(usize::MAX);
        let request = zing3d_pipeline::chunk_request_sent(index, frames, &sent);
        let names: Vec<String> = frames.iter().map(|f| f.name.clone()).collect();
        let partial = sent.len() < frames.len();
        let mut outcome = StoredOutcome::failed("the VLM runner gave no outcome");
        let report = runner.run(std::iter::once(request), |o| {
            let (graph, failed) = match &o.result {
                Ok(g) if partial => (Some(StoredGraph(g.spread_onto(&sent, &names))), None),
                Ok(g) => (Some(StoredGraph(g.clone())), None),
                Err(f) => (None, Some(f.reason.clone())),
            };
            let frames_sent = partial.then(|| sent.iter().filter_map(|&i| names.get(i).cloned()).collect());
            outcome = StoredOutcome { graph, failed, calls: o.calls.clone(), frames_sent };
        });
        for c in &report.calls {
            self.metrics.record_call(c.latency_ms / 1000.0);
        }
        Ok(outcome)
    }

    /// Stores an answer before it is applied. Only answers are stored: a failed call is tried again
    /// after a restart. An answer that cannot be encoded fails the chunk (it could not be replayed).
    fn store_answer(&self, live: &Live, ci: u64, outcome: StoredOutcome) -> StoredOutcome {
        if outcome.graph.is_none() || self.is_deleted() {
            return outcome;
        }
        match serde_json::to_string(&outcome) {
            Ok(text) => {
                if let Err(e) = live.store.put_answer(&self.id, ci, &text) {
                    tracing::error!(session = %self.id, chunk = ci, "cannot store the answer: {e}");
                }
                outcome
            }
            Err(e) => StoredOutcome {
                graph: None,
                failed: Some(e.to_string()),
                calls: outcome.calls,
                frames_sent: outcome.frames_sent,
            },
        }
    }

    /// Decodes the kept frames of `range`: from the store's bytes, or from the dataset. Frames that do
    /// not decode are skipped with a warning.
    fn load_frames(&self, live: &Live, range: std::ops::Range<u64>) -> Result<(Vec<Frame>, Vec<String>)> {
        let rows = live.store.kept_frames(&self.id, range)?;
        let mut frames = Vec::with_capacity(rows.len());
        let mut warnings = Vec::new();
        for row in rows {
            let kept = usize::try_from(row.kept_index.unwrap_or(0)).unwrap_or(usize::MAX);
            let loaded = match (&live.dataset, &self.spec.source) {
                (Some(d), _) => d.load(kept).map_err(ServerError::from),
                (None, Source::Frames { intrinsics, depth_units_per_metre }) => {
                    decode_row(&row, &self.id, intrinsics, *depth_units_per_metre, &live.image_limits)
                }
                _ => Err(ServerError::Frame("no frame source".into())),
            };
            match loaded {
                Ok(mut f) => {
                    f.index = kept;
                    frames.push(f);
                }
                Err(e) => warnings.push(format!("frame {} ({}) skipped: {e}", row.seq, row.name)),
            }
        }
        Ok((frames, warnings))
    }
}
