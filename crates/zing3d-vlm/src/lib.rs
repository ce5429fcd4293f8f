//! The VLM layer of zing3d: chunks of posed RGB frames in, 2D scene graphs out.
//!
//! # Concepts
//! - A **chunk** ([`ChunkRequest`]) is a few consecutive frames. One VLM call per chunk returns a
//!   **2D scene graph** ([`SceneGraph2d`]): the room type, the objects (id unique in the chunk,
//!   open-vocabulary label, description, category, room type, one box per frame in which the
//!   object is visible, optional masks) and relations `(subject, predicate, object)` between them.
//!   Cross-view association inside a chunk is the VLM's job; walls, floors and ceilings are left
//!   out (by the prompt, and by [`is_structural_label`] after parsing).
//! - A **backend** ([`VlmBackend`]) turns a call into answer text: [`GeminiBackend`],
//!   [`OpenAiBackend`] (vLLM, Ollama, llama.cpp, LM Studio, OpenAI) or [`ReplayBackend`]
//!   (recorded `chunk_NN.json` answers, offline and deterministic). Select one by name
//!   (`gemini`, `openai`, `replay:<dir>`) in [`VlmConfig`] and build it with [`build_backend`].
//! - **Box conventions** differ by model ([`BoxConvention`]); answers are normalised at parse time
//!   to pixel boxes of the original frame ([`ChunkGraph`]).
//! - The **runner** ([`VlmRunner`]) runs chunks with bounded concurrency, delivers outcomes in
//!   chunk order, retries an invalid answer once with the error fed back, records failed chunks
//!   and goes on, caches valid answers on disk ([`AnswerCache`]) and accounts for every call
//!   ([`RunReport`]).
//!
//! # Features
//! - `http` (default): the network backends ([`GeminiBackend`], [`OpenAiBackend`]), their
//!   transport ([`HttpTransport`]) and the async runner ([`VlmRunner`]), with reqwest, rustls and
//!   tokio. Without it the crate is the VLM contract alone: the [`VlmBackend`] trait, requests and
//!   replies, prompts, lenient parsing and strict validation, replays and the answer cache, with no
//!   HTTP stack or async runtime (the simulator and the query layer take it so).
//!
//! # Implementation
//! - [`encode_frames`] JPEG-encodes frames, downscaling to fit the 20 MB inline request limit.
//! - [`chunk_prompt`] renders the versioned template `prompts/chunk_2dsg.v2.txt` (the compact prompt;
//!   `chunk_2dsg.v1` stays selectable), and [`ImageTokenRule`] estimates what a provider does not report.
//! - [`HttpTransport`] does timeouts, retries with backoff and jitter on 429/5xx honouring
//!   `Retry-After`, and a requests-per-minute limit.
//! - [`parse_chunk_answer`] repairs JSON leniently, then validates strictly, returning warnings.
//! - [`vlm_check`] makes one tiny request and diagnoses failures for `zing3d vlm-check`.
//!
//! ```no_run
//! use zing3d_vlm::{VlmConfig, VlmOverrides, VlmRunner};
//! # fn frames() -> Vec<zing3d_vlm::ChunkRequest> { Vec::new() }
//! let cfg = VlmConfig::default().resolve(&VlmOverrides {
//!     backend: Some("replay:../shared/data/icl_livingroom1/reference_2dsg".into()),
//!     ..VlmOverrides::default()
//! })?;
//! let runner = VlmRunner::from_config(&cfg)?;
//! let report = runner.run(frames(), |outcome| match &outcome.result {
//!     Ok(graph) => println!("chunk {}: {} objects", outcome.chunk_index, graph.objects.len()),
//!     Err(failure) => eprintln!("chunk {} failed: {}", outcome.chunk_index, failure.reason),
//! });
//! println!("{} of {} chunks, {} input tokens", report.chunks_ok, report.chunks, report.totals.input_tokens);
//! # Ok::<(), zing3d_vlm::Error>(())
//! ```

#![deny(missing_docs)]

mod backend;
mod cache;
mod check;
mod config;
mod encode;
mod error;
mod exec;
#[cfg(feature = "http")]
mod gemini;
mod mask;
#[cfg(feature = "http")]
mod openai;
mod parse;
mod prompt;
mod prune;
mod repair;
mod replay;
#[cfg(feature = "http")]
mod runner;
mod tokens;
#[cfg(feature = "http")]
mod transport;
mod transport_config;
mod usage;

use std::sync::Arc;

pub use backend::{
    BoxFuture, ChunkFrame, ChunkRequest, EncodedImage, Feedback, VlmBackend, VlmCall, VlmReply,
};
pub use cache::{AnswerCache, CACHE_FORMAT, CACHE_VERSION, CacheEntry};
pub use check::{CheckReport, Diagnosis, call_text, text_call_key, vlm_check};
pub use config::{
    ApiKey, BackendKind, BoxConventionSetting, CACHE_DIR_ENV, DEFAULT_GEMINI_BASE_URL, DEFAULT_GEMINI_MODEL,
    DEFAULT_OPENAI_BASE_URL, DEFAULT_OPENAI_MODEL, GEMINI_API_KEY_ENV, GEMINI_BASE_URL_ENV,
    OPENAI_API_KEY_ENV, OPENAI_BASE_URL_ENV, ResolvedVlmConfig, VlmConfig, VlmOverrides,
};
pub use encode::{
    GEMINI_INLINE_LIMIT_BYTES, ImageEncodeConfig, MIN_LONG_SIDE_PX, REQUEST_OVERHEAD_BYTES, base64_len,
    encode_frames, parse_image_side, planned_sizes, sent_size,
};
pub use error::{Error, Result, redact};
#[cfg(feature = "http")]
pub use gemini::{GeminiBackend, GeminiSettings};
pub use mask::{MAX_MASK_SIDE_PX, decode_mask_png, fit_mask_to_box, mask_area_px};
#[cfg(feature = "http")]
pub use openai::{OpenAiBackend, OpenAiSettings};
pub use parse::{
    AnswerLimits, LenientJson, ParseContext, parse_chunk_answer, parse_json_lenient,
    parse_json_lenient_within,
};
pub use prompt::{
    CHUNK_2DSG_PROMPT, CHUNK_2DSG_PROMPT_V1, COMPACT_ANSWER_RULE, MAX_RELEVANT_OBJECTS, PromptTemplate,
    RETRY_FEEDBACK_PROMPT, TASK_PRUNE_PROMPT, chunk_prompt, chunk_prompt_template, chunk_prompt_with,
    is_compact, retry_feedback_prompt, task_prune_prompt,
};
pub use prune::{PruneAnswer, RelevantObject, parse_prune_answer, prune_response_schema};
pub use repair::{DEFAULT_MAX_DEPTH, RepairActions, RepairError, repair_json, repair_json_within};
pub use replay::ReplayBackend;
#[cfg(feature = "http")]
pub use runner::{
    ChunkFailure, ChunkOutcome, FailedChunk, RUN_REPORT_FORMAT, RUN_REPORT_VERSION, RunOptions, RunReport,
    VlmRunner,
};
pub use tokens::{
    CHARS_PER_TOKEN, GEMINI_SMALL_IMAGE_PX, GEMINI_TILE_PX, GEMINI_TOKENS_PER_TILE, GEMINI3_TOKENS_PER_IMAGE,
    ImageTokenRule, ModelPrice, PriceTable, RunCost, text_tokens,
};
#[cfg(feature = "http")]
pub use transport::{HttpTransport, JsonResponse, install_crypto_provider};
pub use transport_config::{DEFAULT_MAX_RESPONSE_BYTES, TransportConfig, parse_retry_after};
pub use usage::{CallRecord, CallStatus, TokenUsage, UsageTotals};
// The 2D scene graph is this layer's output: its types are re-exported from the crate that owns them.
pub use zing3d_scene2d::{
    BoxConvention, BoxOutcome, CATEGORIES, ChunkGraph, ChunkObject, FrameBox, ImageSizes, MASK_THRESHOLD,
    ModelResize, Object2d, ObjectView, PixelBox, QWEN_FACTOR, QWEN25_MAX_PIXELS, QWEN25_MIN_PIXELS,
    Relation2d, SCENE_GRAPH_2D_FORMAT, SCENE_GRAPH_2D_VERSION, SceneGraph2d, compact_response_schema,
    is_structural_label, pixel_box_from_model, qwen_smart_resize, response_schema, scene_graph_2d_schema,
    unclipped_pixel_box,
};

/// Builds the backend a resolved configuration names.
///
/// # Errors
/// [`Error::MissingApiKey`] for Gemini without a key; [`Error::Config`] for a missing replay
/// directory or bad transport settings.
pub fn build_backend(cfg: &ResolvedVlmConfig) -> Result<Arc<dyn VlmBackend>> {
    Ok(match &cfg.backend {
        #[cfg(feature = "http")]
        BackendKind::Gemini => {
            let s = &cfg.settings;
            let api_key = cfg.api_key.clone().ok_or_else(|| Error::MissingApiKey {
                backend: "gemini".into(),
                env_var: cfg.api_key_env.into(),
            })?;
            Arc::new(GeminiBackend::new(GeminiSettings {
                base_url: cfg.base_url.clone(),
                model: cfg.model.clone(),
                api_key,
                temperature: s.temperature,
                max_output_tokens: s.max_output_tokens,
                thinking_budget: s.thinking_budget,
                box_convention: cfg.box_convention,
                masks: s.masks,
                structured_output: s.structured_output,
                transport: s.transport.clone(),
            })?)
        }
        #[cfg(feature = "http")]
        BackendKind::OpenAi => Arc::new(OpenAiBackend::new(OpenAiSettings {
            base_url: cfg.base_url.clone(),
            model: cfg.model.clone(),
            api_key: cfg.api_key.clone(),
            temperature: cfg.settings.temperature,
            max_output_tokens: cfg.settings.max_output_tokens,
            box_convention: cfg.box_convention,
            structured_output: cfg.settings.structured_output,
            transport: cfg.settings.transport.clone(),
        })?),
        #[cfg(not(feature = "http"))]
        BackendKind::Gemini | BackendKind::OpenAi => {
            return Err(Error::Config(format!(
                "the {} backend talks HTTP: this build of zing3d-vlm has no `http` feature",
                cfg.backend.name()
            )));
        }
        BackendKind::Replay(dir) => Arc::new(
            ReplayBackend::new(dir, cfg.box_convention)?
                .with_max_answer_bytes(cfg.settings.limits.max_answer_bytes),
        ),
        BackendKind::Sim => {
            return Err(Error::Config(
                "the sim backend answers a synthetic dataset: build it with zing3d-synth's SimVlm and pass it \
                 to VlmRunner::with_backend (zing3d build --vlm sim does this)"
                    .into(),
            ));
        }
    })
}
