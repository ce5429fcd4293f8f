//! Replay backend: answers chunk N with the recorded `chunk_NN.json` of a directory.
//!
//! The file's text goes through the same parser and validation as a live answer, so a whole run
//! can be repeated offline and deterministically (e.g. over `icl_livingroom1/reference_2dsg/`).

use std::path::{Path, PathBuf};

use crate::backend::{BoxFuture, VlmBackend, VlmCall, VlmReply};
use crate::error::{Error, Result};
use crate::usage::TokenUsage;
use zing3d_scene2d::BoxConvention;

/// The replay backend.
#[derive(Debug, Clone)]
pub struct ReplayBackend {
    dir: PathBuf,
    model: String,
    box_convention: BoxConvention,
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
        Ok(Self { dir: dir.to_owned(), model: format!("replay:{}", dir.display()), box_convention })
    }

    /// File holding the answer for a chunk: `chunk_NN.json` (at least two digits).
    #[must_use]
    pub fn answer_path(&self, chunk_index: usize) -> PathBuf {
        self.dir.join(format!("chunk_{chunk_index:02}.json"))
    }

    /// Reads the recorded answer text of a chunk.
    ///
    /// # Errors
    /// [`Error::ReplayMissing`] or [`Error::Io`].
    pub fn answer_text(&self, chunk_index: usize) -> Result<String> {
        let path = self.answer_path(chunk_index);
        std::fs::read_to_string(&path).map_err(|source| {
            if source.kind() == std::io::ErrorKind::NotFound {
                Error::ReplayMissing { chunk_index, path }
            } else {
                Error::Io { action: "read", path, source }
            }
        })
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
