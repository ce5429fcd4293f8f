//! The backend trait and the request/answer types every backend shares.

use std::fmt;
use std::future::Future;
use std::pin::Pin;
use std::sync::Arc;

use image::RgbImage;

use crate::error::Result;
use crate::usage::TokenUsage;
use zing3d_scene2d::{BoxConvention, ImageSizes};

/// A boxed, sendable future, the return type of [`VlmBackend::call`].
pub type BoxFuture<'a, T> = Pin<Box<dyn Future<Output = T> + Send + 'a>>;

/// One frame of a chunk, as the engine hands it over.
#[derive(Debug, Clone)]
pub struct ChunkFrame {
    /// Frame name (file stem), e.g. `00005`.
    pub name: String,
    /// The RGB image at its original size.
    pub image: Arc<RgbImage>,
}

/// One chunk of posed frames to turn into a 2D scene graph.
#[derive(Debug, Clone)]
pub struct ChunkRequest {
    /// Index of the chunk in the run (0-based); replay answers chunk N with `chunk_NN.json`.
    pub chunk_index: usize,
    /// The chunk's frames, in order.
    pub frames: Vec<ChunkFrame>,
}

impl ChunkRequest {
    /// Frame names, in order.
    #[must_use]
    pub fn frame_names(&self) -> Vec<String> {
        self.frames.iter().map(|f| f.name.clone()).collect()
    }
}

/// A JPEG-encoded image ready to send.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct EncodedImage {
    /// Frame name.
    pub name: String,
    /// JPEG bytes.
    pub jpeg: Arc<Vec<u8>>,
    /// Original and sent sizes.
    pub sizes: ImageSizes,
}

/// The previous, invalid answer and why it was rejected, for the validation retry.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Feedback {
    /// The model's previous answer text.
    pub previous_answer: String,
    /// The rendered feedback prompt (contains the validation error).
    pub message: String,
}

/// One model call: a prompt, images, an optional response schema and optional feedback.
///
/// Chunk calls carry the chunk's frames; text-only calls (task pruning, `vlm-check`) carry none.
#[derive(Debug, Clone)]
pub struct VlmCall {
    /// Chunk this call is for (0 for calls that are not about a chunk).
    pub chunk_index: usize,
    /// Names of the chunk's frames, in order (also when `images` is empty).
    pub frame_names: Vec<String>,
    /// The rendered prompt.
    pub prompt: String,
    /// Images, in order, sent after the prompt.
    pub images: Vec<EncodedImage>,
    /// Sizes of the chunk's images as sent, in order; also for a backend that takes no images (a
    /// simulator, a replay), as they would be sent: token estimates and resolution models read them.
    pub image_sizes: Vec<ImageSizes>,
    /// JSON Schema the answer must follow (structured output), if any.
    pub response_schema: Option<serde_json::Value>,
    /// Set on the validation retry: the previous answer and the error, sent as further turns.
    pub feedback: Option<Feedback>,
}

/// What a backend returns for a call: the answer text and its cost.
#[derive(Debug, Clone, PartialEq)]
pub struct VlmReply {
    /// The model's answer text (JSON expected, possibly malformed).
    pub text: String,
    /// Token counts.
    pub tokens: TokenUsage,
    /// HTTP requests made (1 + retries); 0 for backends without network.
    pub http_requests: u32,
    /// Request body size, in bytes (0 for backends without network).
    pub request_bytes: usize,
}

/// A VLM backend: Gemini, an OpenAI-compatible server, a replay directory, or a simulator.
///
/// Implementations only turn a [`VlmCall`] into answer text; encoding, parsing, validation,
/// retries after invalid answers, caching and concurrency are done once by [`crate::VlmRunner`].
/// To write a new backend (e.g. a simulated VLM) implement [`VlmBackend::call`] by returning the
/// JSON text of a [`crate::SceneGraph2d`]; the defaults of the other methods fit most backends.
pub trait VlmBackend: Send + Sync + fmt::Debug {
    /// Backend name: `gemini`, `openai`, `replay`, ...
    fn name(&self) -> &str;

    /// Model name as sent to the server.
    fn model(&self) -> &str;

    /// How this model writes boxes.
    fn box_convention(&self) -> BoxConvention;

    /// Settings that change answers (temperature, thinking budget, ...), as a stable string for
    /// cache keys. Never include secrets.
    fn settings_key(&self) -> String {
        String::new()
    }

    /// Whether the backend looks at images (replay and simulators do not need them encoded).
    fn wants_images(&self) -> bool {
        true
    }

    /// Whether answers are worth caching on disk (false for local, free backends).
    fn cacheable(&self) -> bool {
        true
    }

    /// Whether to ask the model for segmentation masks.
    fn wants_masks(&self) -> bool {
        false
    }

    /// Whether its answers were recorded for frames named in them (a replay), rather than made for
    /// this request: one that names none of the request's frames is then refused unless
    /// [`crate::AnswerLimits::accept_foreign_frames`]. A live model's frame names are labels it may
    /// garble, and its boxes are read by position with a warning.
    fn replays_recordings(&self) -> bool {
        false
    }

    /// Makes the call.
    fn call<'a>(&'a self, call: &'a VlmCall) -> BoxFuture<'a, Result<VlmReply>>;
}
