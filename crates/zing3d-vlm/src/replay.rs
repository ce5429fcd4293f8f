//! Replay backend: answers chunk N with the recorded `chunk_NN.json` of a directory.
//!
//! The file's text goes through the same parser and validation as a live answer, so a whole run
//! can be repeated offline and deterministically (e.g. over `icl_livingroom1/reference_2dsg/`).

use std::io::Read as _;
use std::path::{Path, PathBuf};

use crate::backend::{BoxFuture, VlmBackend, VlmCall, VlmReply};
use crate::error::{Error, Result};
use crate::parse::AnswerLimits;
use crate::usage::TokenUsage;
use zing3d_scene2d::BoxConvention;

/// The replay backend.
#[derive(Debug, Clone)]
pub struct ReplayBackend {
    dir: PathBuf,
    model: String,
    box_convention: BoxConvention,
    max_answer_bytes: usize,
}

impl ReplayBackend {
    /// Replays `dir`, whose boxes are in `box_convention` (the reference files use Gemini's).
    ///
    /// # Errors
    /// [`Error::Config`] when `dir` is not a directory.
    pub fn new(dir: &Path, box_convention: BoxConvention) -> Result<Self> {
        if !dir.is_dir() {
            return Err(Error::Config(format!("replay directory {} does not exist", dir.display())));
        }
        Ok(Self {
            dir: dir.to_owned(),
            model: format!("replay:{}", dir.display()),
            box_convention,
            max_answer_bytes: AnswerLimits::default().max_answer_bytes,
        })
    }

    /// The same replay, refusing answer files over `max_answer_bytes` by their size, before reading
    /// them (the parser's [`AnswerLimits::max_answer_bytes`]; its default without this).
    #[must_use]
    pub fn with_max_answer_bytes(mut self, max_answer_bytes: usize) -> Self {
        self.max_answer_bytes = max_answer_bytes;
        self
    }

    /// File holding the answer for a chunk: `chunk_NN.json` (at least two digits).
    #[must_use]
    pub fn answer_path(&self, chunk_index: usize) -> PathBuf {
        self.dir.join(format!("chunk_{chunk_index:02}.json"))
    }

    /// Reads the recorded answer text of a chunk. Its size is checked first, from the file's metadata,
    /// and the read stops one byte past the limit (a file that grows meanwhile, or a pipe), so an
    /// oversized file is never read whole.
    ///
    /// # Errors
    /// [`Error::ReplayMissing`], [`Error::ReplayTooLarge`] or [`Error::Io`].
    pub fn answer_text(&self, chunk_index: usize) -> Result<String> {
        let path = self.answer_path(chunk_index);
        let io = |action: &'static str, path: &Path, source: std::io::Error| {
            if source.kind() == std::io::ErrorKind::NotFound {
                Error::ReplayMissing { chunk_index, path: path.to_owned() }
            } else {
                Error::Io { action, path: path.to_owned(), source }
            }
        };
        let file = std::fs::File::open(&path).map_err(|e| io("open", &path, e))?;
        let limit = self.max_answer_bytes;
        let too_large = |bytes: u64| Error::ReplayTooLarge { path: path.clone(), bytes, limit };
        let bytes = file.metadata().map_err(|e| io("read the size of", &path, e))?.len();
        if bytes > limit as u64 {
            return Err(too_large(bytes));
        }
        let mut text = String::with_capacity(usize::try_from(bytes).unwrap_or(0));
        file.take(limit as u64 + 1).read_to_string(&mut text).map_err(|e| io("read", &path, e))?;
        if text.len() > limit {
            return Err(too_large(text.len() as u64));
        }
        Ok(text)
    }
}

impl VlmBackend for ReplayBackend {
    fn name(&self) -> &str {
        "replay"
    }

    fn model(&self) -> &str {
        &self.model
    }

    fn box_convention(&self) -> BoxConvention {
        self.box_convention
    }

    fn wants_images(&self) -> bool {
        false
    }

    fn cacheable(&self) -> bool {
        false
    }

    fn replays_recordings(&self) -> bool {
        true
    }

    fn call<'a>(&'a self, call: &'a VlmCall) -> BoxFuture<'a, Result<VlmReply>> {
        let result = self.answer_text(call.chunk_index).map(|text| VlmReply {
            text,
            tokens: TokenUsage::default(),
            http_requests: 0,
            request_bytes: 0,
        });
        Box::pin(std::future::ready(result))
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;

    #[test]
    fn an_oversized_replay_file_is_refused_by_its_size_without_reading() {
        // Hardening issue, item 19: a 400 MB chunk file was read whole (1.6 GB peak) before the
        // answer's size was checked.
        let dir = tempfile::tempdir().unwrap();
        let replay =
            ReplayBackend::new(dir.path(), BoxConvention::GeminiYxyx1000).unwrap().with_max_answer_bytes(64);
        // 400 MB that were never written (a sparse file): reading it would take them all.
        let big = std::fs::File::create(replay.answer_path(0)).unwrap();
        big.set_len(400 << 20).unwrap();
        let started = std::time::Instant::now();
        match replay.answer_text(0) {
            // The size reported is the file's whole length: it came from the metadata, not a read
            // (which stops one byte past the limit).
            Err(Error::ReplayTooLarge { bytes, limit, .. }) => assert_eq!((bytes, limit), (400 << 20, 64)),
            other => panic!("{other:?}"),
        }
        assert!(started.elapsed().as_millis() < 500, "{:?}", started.elapsed());
        let e = replay.answer_text(0).unwrap_err().to_string();
        assert!(e.contains("chunk_00.json") && e.contains("limits.max_answer_bytes"), "{e}");
        // Within the limit, the answer reads; over it by a byte, it is refused.
        std::fs::write(replay.answer_path(1), "x".repeat(64)).unwrap();
        assert_eq!(replay.answer_text(1).unwrap().len(), 64);
        std::fs::write(replay.answer_path(2), "x".repeat(65)).unwrap();
        assert!(matches!(replay.answer_text(2), Err(Error::ReplayTooLarge { bytes: 65, .. })));
        assert!(matches!(replay.answer_text(3), Err(Error::ReplayMissing { chunk_index: 3, .. })));
    }
}
