//! Content-addressed on-disk cache of validated answers.
//!
//! The key is the SHA-256 of everything that determines the answer: backend, model, box
//! convention, backend settings (temperature, thinking budget, ...), prompt version and rendered
//! prompt, response schema, and each image's name, sizes and JPEG bytes (length-prefixed). API
//! keys are never part of the key or the entry. An entry is
//! `<dir>/<first 2 hex>/<64 hex>.json` holding the answer text and its original token counts;
//! it is written to a temporary file in the same directory and renamed, so readers never see a
//! partial entry. Only answers that validated are stored; a cached answer is parsed again on
//! reading, by the same parser.

use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};
use sha2::{Digest, Sha256};

use crate::backend::{VlmBackend, VlmCall};
use crate::error::{Error, Result};
use crate::usage::TokenUsage;

/// Format name of a cache entry.
pub const CACHE_FORMAT: &str = "zing3d.vlm_cache";
/// Format version of a cache entry (and of the key derivation).
pub const CACHE_VERSION: u32 = 1;

/// A cached answer.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CacheEntry {
    /// [`CACHE_FORMAT`].
    pub format: String,
    /// [`CACHE_VERSION`].
    pub version: u32,
    /// Backend that answered.
    pub backend: String,
    /// Model that answered.
    pub model: String,
    /// Prompt version.
    pub prompt_version: String,
    /// The validated answer text.
    pub answer: String,
    /// Token counts of the original call.
    pub tokens: TokenUsage,
}

/// The on-disk cache.
#[derive(Debug, Clone)]
pub struct AnswerCache {
    dir: PathBuf,
}

impl AnswerCache {
    /// Opens (creating) the cache directory.
    ///
    /// # Errors
    /// [`Error::Io`] when the directory cannot be created.
    pub fn open(dir: &Path) -> Result<Self> {
        std::fs::create_dir_all(dir).map_err(|source| Error::Io {
            action: "create cache dir",
            path: dir.to_owned(),
            source,
        })?;
        Ok(Self { dir: dir.to_owned() })
    }

    /// The cache directory.
    #[must_use]
    pub fn dir(&self) -> &Path {
        &self.dir
    }

    /// The key of a call (hex SHA-256), see the module docs.
    #[must_use]
    pub fn key(backend: &dyn VlmBackend, prompt_version: &str, call: &VlmCall) -> String {
        let mut h = Sha256::new();
        let mut field = |bytes: &[u8]| {
            h.update((bytes.len() as u64).to_le_bytes());
            h.update(bytes);
        };
        field(format!("{CACHE_FORMAT}/v{CACHE_VERSION}").as_bytes());
        field(backend.name().as_bytes());
        field(backend.model().as_bytes());
        field(backend.box_convention().key().as_bytes());
        field(backend.settings_key().as_bytes());
        field(prompt_version.as_bytes());
        field(call.prompt.as_bytes());
        field(call.response_schema.as_ref().map(ToString::to_string).unwrap_or_default().as_bytes());
        for name in &call.frame_names {
            field(name.as_bytes());
        }
        for img in &call.images {
            field(img.name.as_bytes());
            let s = img.sizes;
            field(
                format!(
                    "{}x{}->{}x{}",
                    s.original_width_px, s.original_height_px, s.sent_width_px, s.sent_height_px
                )
                .as_bytes(),
            );
            field(img.jpeg.as_slice());
        }
        let digest = h.finalize();
        digest.iter().map(|b| format!("{b:02x}")).collect()
    }

    fn path_of(&self, key: &str) -> PathBuf {
        let prefix = key.get(..2).unwrap_or("xx");
        self.dir.join(prefix).join(format!("{key}.json"))
    }

    /// The entry for `key`, if present and readable. Unreadable entries count as misses (and are
    /// logged), since the cache is only an optimisation.
    #[must_use]
    pub fn get(&self, key: &str) -> Option<CacheEntry> {
        let path = self.path_of(key);
        let text = std::fs::read_to_string(&path).ok()?;
        match serde_json::from_str::<CacheEntry>(&text) {
            Ok(e) if e.format == CACHE_FORMAT && e.version == CACHE_VERSION => Some(e),
            Ok(_) => None,
            Err(e) => {
                tracing::warn!(path = %path.display(), error = %e, "ignoring unreadable cache entry");
                None
            }
        }
    }

    /// Stores an entry atomically and durably ([`zing3d_io::write_atomic`]).
    ///
    /// # Errors
    /// [`Error::Io`] when the entry cannot be written.
    pub fn put(&self, key: &str, entry: &CacheEntry) -> Result<()> {
        let path = self.path_of(key);
        let parent = path.parent().unwrap_or(&self.dir).to_owned();
        std::fs::create_dir_all(&parent).map_err(|source| Error::Io {
            action: "create cache dir",
            path: parent.clone(),
            source,
        })?;
        let bytes = serde_json::to_vec_pretty(entry)
            .map_err(|e| Error::Document { path: path.clone(), detail: e.to_string() })?;
        zing3d_io::write_atomic(&path, &bytes).map_err(|source| Error::Io {
            action: "write cache entry",
            path: path.clone(),
            source,
        })
    }
}
