//! Running chunk calls: bounded concurrency, results in chunk order, validation retry, cache.
//!
//! For each chunk request, in order of the input:
//! 1. encode the frames as JPEG within the request limit (skipped for backends without images);
//! 2. render the chunk prompt for the model's box convention;
//! 3. look the call up in the cache; a hit is parsed and returned without any request;
//! 4. call the backend; parse and validate the answer; if it is invalid, call once more with the
//!    previous answer and the validation error fed back (`validation_retries` times);
//! 5. a valid answer is cached; otherwise the chunk is recorded as failed with its reason and the
//!    run goes on.
//!
//! At most `concurrency` chunks are in flight. Outcomes are handed to the callback on the calling
//! thread in input order, as soon as all earlier chunks are done.

use std::collections::BTreeMap;
use std::sync::Arc;
use std::time::Instant;

use serde::{Deserialize, Serialize};
use tokio::sync::Semaphore;

use crate::backend::{ChunkRequest, EncodedImage, Feedback, VlmBackend, VlmCall, VlmReply};
use crate::cache::{AnswerCache, CACHE_FORMAT, CACHE_VERSION, CacheEntry};
use crate::config::ResolvedVlmConfig;
use crate::encode::{ImageEncodeConfig, encode_frames, planned_sizes};
use crate::error::{Error, Result};
use crate::parse::{AnswerLimits, ParseContext, parse_chunk_answer};
use crate::prompt::{
    CHUNK_2DSG_PROMPT, PromptTemplate, chunk_prompt_template, chunk_prompt_with, is_compact,
    retry_feedback_prompt,
};
use crate::tokens::{ImageTokenRule, PriceTable, RunCost, text_tokens};
use crate::transport_config::timed;
use crate::usage::{CallRecord, CallStatus, UsageTotals};
use zing3d_scene2d::ImageSizes;
use zing3d_scene2d::{ChunkGraph, compact_response_schema, response_schema};

/// Chunks prepared ahead per call slot (encoding overlaps calls in flight).
const PREFETCH_FACTOR: usize = 2;

/// Semaphores shared by the chunk tasks of a run.
#[derive(Debug)]
struct Limits {
    /// Calls in flight (K).
    calls: Semaphore,
    /// Frame encoders running.
    encoders: Semaphore,
}

/// Format name of the run report.
pub const RUN_REPORT_FORMAT: &str = "zing3d.vlm_run_report";
/// Format version of the run report (2: `wall_time_secs` became `wall_time_s`, as every duration in
/// zing3d is named; a version 1 report still reads).
pub const RUN_REPORT_VERSION: u32 = 2;

/// How chunks are run.
#[derive(Debug, Clone)]
pub struct RunOptions {
    /// Chunk calls in flight (at least 1).
    pub concurrency: usize,
    /// Retries after an invalid answer.
    pub validation_retries: u32,
    /// Send the response schema.
    pub structured_output: bool,
    /// Image encoding.
    pub image: ImageEncodeConfig,
    /// Answer cache; `None` disables it.
    pub cache: Option<AnswerCache>,
    /// Bounds on an answer (bytes, depth, objects, relations, text lengths).
    pub limits: AnswerLimits,
    /// Decode the masks answers carry (the configuration's `masks`; a backend that asks for masks
    /// has them decoded whatever this says). Off, masks cost nothing.
    pub masks: bool,
    /// How image tokens are estimated where the server does not report them; `None` picks by backend
    /// and model ([`ImageTokenRule::for_model`]).
    pub image_token_rule: Option<ImageTokenRule>,
    /// Prices by model, for the run's cost.
    pub prices: PriceTable,
    /// The chunk prompt (the compact [`CHUNK_2DSG_PROMPT`] by default); a compact one goes with the
    /// compact response schema.
    pub chunk_prompt: PromptTemplate,
}

impl Default for RunOptions {
    fn default() -> Self {
        Self {
            concurrency: 4,
            validation_retries: 1,
            structured_output: true,
            image: ImageEncodeConfig::default(),
            cache: None,
            limits: AnswerLimits::default(),
            masks: false,
            image_token_rule: None,
            prices: PriceTable::new(),
            chunk_prompt: CHUNK_2DSG_PROMPT,
        }
    }
}

/// Why a chunk has no graph.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct ChunkFailure {
    /// Human-readable reason (redacted).
    pub reason: String,
    /// The last answer text, when the model answered but the answer did not validate.
    pub last_answer: Option<String>,
}

/// The outcome of one chunk.
#[derive(Debug, Clone)]
pub struct ChunkOutcome {
    /// Chunk index (from the request).
    pub chunk_index: usize,
    /// The graph, or why there is none.
    pub result: std::result::Result<ChunkGraph, ChunkFailure>,
    /// One record per model call made (or one `Cached` record).
    pub calls: Vec<CallRecord>,
}

/// A failed chunk in the run report.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct FailedChunk {
    /// Chunk index.
    pub chunk_index: usize,
    /// Why it failed.
    pub reason: String,
}

/// What a run did and cost.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RunReport {
    /// [`RUN_REPORT_FORMAT`].
    pub format: String,
    /// [`RUN_REPORT_VERSION`].
    pub version: u32,
    /// Backend name.
    pub backend: String,
    /// Model.
    pub model: String,
    /// Chunk prompt version.
    pub prompt_version: String,
    /// Box convention key.
    pub box_convention: String,
    /// Concurrency used.
    pub concurrency: usize,
    /// Chunks run.
    pub chunks: usize,
    /// Chunks with a graph.
    pub chunks_ok: usize,
    /// Chunks without one, with reasons.
    pub failed: Vec<FailedChunk>,
    /// Warnings of all chunks, prefixed with the chunk index.
    pub warnings: Vec<String>,
    /// Totals over the calls.
    pub totals: UsageTotals,
    /// How image tokens were estimated where the server reported none (`gemini-tiles`, ...).
    #[serde(default)]
    pub image_token_rule: String,
    /// What the run cost, when the model has a price in the configuration (`[prices."<model>"]`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub cost: Option<RunCost>,
    /// Every call.
    pub calls: Vec<CallRecord>,
    /// Wall time of the run, in seconds.
    #[serde(alias = "wall_time_secs")]
    pub wall_time_s: f64,
}

/// Runs chunk calls against a backend from synchronous code (owns a tokio runtime).
#[derive(Debug)]
pub struct VlmRunner {
    backend: Arc<dyn VlmBackend>,
    opts: Arc<RunOptions>,
    runtime: tokio::runtime::Runtime,
}

impl VlmRunner {
    /// Creates a runner.
    ///
    /// # Errors
    /// [`Error::Runtime`] when the async runtime cannot start; [`Error::Config`] when
    /// `concurrency` is 0.
    pub fn new(backend: Arc<dyn VlmBackend>, opts: RunOptions) -> Result<Self> {
        if opts.concurrency == 0 {
            return Err(Error::Config("concurrency must be at least 1".into()));
        }
        opts.limits.validate()?;
        let runtime = tokio::runtime::Builder::new_multi_thread()
            .worker_threads(2)
            .thread_name("zing3d-vlm")
            .enable_all()
            .build()
            .map_err(|e| Error::Runtime(e.to_string()))?;
        Ok(Self { backend, opts: Arc::new(opts), runtime })
    }

    /// Builds the backend and the runner from a resolved configuration.
    ///
    /// # Errors
    /// As [`crate::build_backend`], [`AnswerCache::open`] and [`Self::new`].
    pub fn from_config(cfg: &ResolvedVlmConfig) -> Result<Self> {
        Self::with_backend(crate::build_backend(cfg)?, cfg)
    }

    /// A runner over a backend the caller built (a simulator, a custom model), with the run settings
    /// (concurrency, retries, structured output, image encoding, cache) of a resolved configuration.
    ///
    /// # Errors
    /// As [`AnswerCache::open`] and [`Self::new`].
    pub fn with_backend(backend: Arc<dyn VlmBackend>, cfg: &ResolvedVlmConfig) -> Result<Self> {
        let cache = match &cfg.cache_dir {
            Some(dir) if backend.cacheable() => Some(AnswerCache::open(dir)?),
            _ => None,
        };
        Self::new(
            backend,
            RunOptions {
                concurrency: cfg.settings.concurrency,
                validation_retries: cfg.settings.validation_retries,
                structured_output: cfg.settings.structured_output,
                image: cfg.settings.image.clone(),
                cache,
                limits: cfg.settings.limits,
                masks: cfg.settings.masks,
                image_token_rule: ImageTokenRule::parse(
                    &cfg.settings.image_token_rule,
                    cfg.settings.qwen_min_pixels,
                    cfg.settings.qwen_max_pixels,
                )?,
                prices: cfg.settings.prices.clone(),
                chunk_prompt: chunk_prompt_template(&cfg.settings.chunk_prompt)?,
            },
        )
    }

    /// The backend.
    #[must_use]
    pub fn backend(&self) -> &Arc<dyn VlmBackend> {
        &self.backend
    }

    /// The options.
    #[must_use]
    pub fn options(&self) -> &RunOptions {
        &self.opts
    }

    /// Makes one call (e.g. task pruning) from synchronous code.
    ///
    /// # Panics
    /// When called from inside an async runtime, like [`Self::run`].
    ///
    /// # Errors
    /// Whatever the backend returns.
    pub fn call_blocking(&self, call: &VlmCall) -> Result<VlmReply> {
        self.runtime.block_on(self.backend.call(call))
    }

    /// Runs the requests with at most `concurrency` calls in flight and hands each outcome to
    /// `on_chunk` in input order. Requests are taken from the iterator only as slots free up
    /// (at most 2 x `concurrency` chunks are prepared at once).
    ///
    /// # Panics
    /// When called from inside an async runtime (it blocks on its own runtime); call it from
    /// synchronous code or `spawn_blocking`.
    pub fn run<I, F>(&self, requests: I, mut on_chunk: F) -> RunReport
    where
        I: IntoIterator<Item = ChunkRequest>,
        F: FnMut(&ChunkOutcome),
    {
        let start = Instant::now();
        let mut calls = Vec::new();
        let mut failed = Vec::new();
        let mut warnings = Vec::new();
        let mut chunks = 0usize;
        let mut deliver = |o: ChunkOutcome| {
            chunks += 1;
            match &o.result {
                Ok(g) => warnings.extend(g.warnings.iter().map(|w| format!("chunk {}: {w}", o.chunk_index))),
                Err(f) => failed.push(FailedChunk { chunk_index: o.chunk_index, reason: f.reason.clone() }),
            }
            on_chunk(&o);
            calls.extend(o.calls);
        };
        self.runtime.block_on(async {
            let permits = Arc::new(Limits {
                calls: Semaphore::new(self.opts.concurrency),
                // Encoders run in input order (the semaphore is fair), one per core, so the
                // first chunks are ready first instead of all chunks sharing the cores.
                encoders: Semaphore::new(
                    std::thread::available_parallelism().map_or(2, std::num::NonZeroUsize::get),
                ),
            });
            let mut tasks = tokio::task::JoinSet::new();
            // Task id -> (position in the input, chunk index), to report a task that panicked.
            let mut ids = std::collections::HashMap::new();
            let mut pending: BTreeMap<usize, ChunkOutcome> = BTreeMap::new();
            let mut iter = requests.into_iter();
            let (mut next_seq, mut next_deliver) = (0usize, 0usize);
            let mut exhausted = false;
            loop {
                // Up to PREFETCH_FACTOR x K chunks are prepared (JPEG-encoded) at once so encoding
                // overlaps the calls; the semaphore keeps exactly K calls in flight.
                while !exhausted && tasks.len() < self.opts.concurrency * PREFETCH_FACTOR {
                    match iter.next() {
                        Some(req) => {
                            let backend = Arc::clone(&self.backend);
                            let opts = Arc::clone(&self.opts);
                            let permits = Arc::clone(&permits);
                            let seq = next_seq;
                            let chunk_index = req.chunk_index;
                            let handle = tasks.spawn(async move {
                                (seq, process_chunk(backend.as_ref(), &opts, &permits, req).await)
                            });
                            ids.insert(handle.id(), (seq, chunk_index));
                            next_seq += 1;
                        }
                        None => exhausted = true,
                    }
                }
                let Some(joined) = tasks.join_next_with_id().await else {
                    break;
                };
                let (seq, outcome) = match joined {
                    Ok((_, (seq, outcome))) => (seq, outcome),
                    Err(e) => {
                        let Some(&(seq, chunk_index)) = ids.get(&e.id()) else {
                            continue;
                        };
                        (
                            seq,
                            ChunkOutcome {
                                chunk_index,
                                result: Err(ChunkFailure {
                                    reason: format!("chunk task failed: {e}"),
                                    last_answer: None,
                                }),
                                calls: Vec::new(),
                            },
                        )
                    }
                };
                pending.insert(seq, outcome);
                while let Some(o) = pending.remove(&next_deliver) {
                    deliver(o);
                    next_deliver += 1;
                }
            }
        });
        let totals = UsageTotals::from_records(&calls);
        let cost = self.opts.prices.get(self.backend.model()).map(|p| {
            p.cost(
                totals.input_tokens,
                totals.output_tokens + totals.thinking_tokens,
                totals.tokens_estimated,
            )
        });
        RunReport {
            format: RUN_REPORT_FORMAT.into(),
            version: RUN_REPORT_VERSION,
            backend: self.backend.name().to_owned(),
            model: self.backend.model().to_owned(),
            prompt_version: self.opts.chunk_prompt.version.to_owned(),
            box_convention: self.backend.box_convention().key(),
            concurrency: self.opts.concurrency,
            chunks,
            chunks_ok: chunks - failed.len(),
            totals,
            image_token_rule: token_rule(self.backend.as_ref(), &self.opts).key(),
            cost,
            failed,
            warnings,
            calls,
            wall_time_s: start.elapsed().as_secs_f64(),
        }
    }

    /// [`Self::run`], collecting the outcomes in input order.
    pub fn run_collect<I>(&self, requests: I) -> (Vec<ChunkOutcome>, RunReport)
    where
        I: IntoIterator<Item = ChunkRequest>,
    {
        let mut out = Vec::new();
        let report = self.run(requests, |o| out.push(o.clone()));
        (out, report)
    }
}

/// Runs one chunk: encode, prompt, cache, call (holding a permit), validate, retry with feedback.
async fn process_chunk(
    backend: &dyn VlmBackend,
    opts: &RunOptions,
    permits: &Limits,
    req: ChunkRequest,
) -> ChunkOutcome {
    let chunk_index = req.chunk_index;
    let mut calls = Vec::new();
    let result = process_inner(backend, opts, permits, req, &mut calls).await;
    ChunkOutcome { chunk_index, result, calls }
}

async fn process_inner(
    backend: &dyn VlmBackend,
    opts: &RunOptions,
    permits: &Limits,
    req: ChunkRequest,
    calls: &mut Vec<CallRecord>,
) -> std::result::Result<ChunkGraph, ChunkFailure> {
    let fail = |reason: String| ChunkFailure { reason, last_answer: None };
    let chunk_index = req.chunk_index;
    let frame_names = req.frame_names();
    if frame_names.is_empty() {
        return Err(fail("chunk has no frames".into()));
    }
    // `sizes` are what answers are read against; `image_sizes` what is (or, for a backend that takes
    // no images, would be) sent: for estimates and simulators.
    type Sizes = Vec<ImageSizes>;
    let (images, sizes, image_sizes): (Vec<EncodedImage>, Sizes, Sizes) = if backend.wants_images() {
        let frames = req.frames;
        let image_cfg = opts.image.clone();
        let _encoder =
            permits.encoders.acquire().await.map_err(|e| fail(format!("encoder limiter closed: {e}")))?;
        let images = tokio::task::spawn_blocking(move || encode_frames(&frames, &image_cfg))
            .await
            .map_err(|e| fail(format!("image encoding task failed: {e}")))?
            .map_err(|e| fail(e.to_string()))?;
        let sizes: Sizes = images.iter().map(|i| i.sizes).collect();
        (images, sizes.clone(), sizes)
    } else {
        let sizes =
            req.frames.iter().map(|f| ImageSizes::unscaled(f.image.width(), f.image.height())).collect();
        (Vec::new(), sizes, planned_sizes(&req.frames, &opts.image))
    };
    let convention = backend.box_convention();
    let sent = sizes.first().map_or((0, 0), |s| (s.sent_width_px, s.sent_height_px));
    let template = opts.chunk_prompt;
    let prompt = chunk_prompt_with(&template, &frame_names, convention, sent, backend.wants_masks())
        .map_err(|e| fail(e.to_string()))?;
    let image_bytes: usize = images.iter().map(|i| i.jpeg.len()).sum();
    // Images of the call: those sent, or, for a backend that takes none, the frames it is handed.
    let n_images = image_sizes.len();
    let mut call = VlmCall {
        chunk_index,
        frame_names: frame_names.clone(),
        prompt,
        images,
        image_sizes,
        response_schema: opts.structured_output.then(|| {
            if is_compact(&template) {
                compact_response_schema(backend.wants_masks())
            } else {
                response_schema(backend.wants_masks())
            }
        }),
        feedback: None,
    };
    let rule = token_rule(backend, opts);
    // Only a recording can be for other frames; a live model answered this request.
    let limits = AnswerLimits {
        accept_foreign_frames: opts.limits.accept_foreign_frames || !backend.replays_recordings(),
        ..opts.limits
    };
    let masks = opts.masks || backend.wants_masks();
    let ctx =
        ParseContext { chunk_index, frame_names: &frame_names, sizes: &sizes, convention, limits, masks };
    let cache = opts.cache.as_ref().filter(|_| backend.cacheable());
    let key = cache.map(|_| AnswerCache::key(backend, template.version, &call));
    if let (Some(cache), Some(key)) = (cache, key.as_deref())
        && let Some(entry) = cache.get(key)
    {
        match parse_chunk_answer(&entry.answer, &ctx) {
            Ok(graph) => {
                calls.push(CallRecord {
                    chunk_index,
                    attempt: 0,
                    http_requests: 0,
                    latency_ms: 0.0,
                    tokens: entry.tokens,
                    images: 0,
                    image_bytes: 0,
                    request_bytes: 0,
                    status: CallStatus::Cached,
                });
                return Ok(graph);
            }
            Err(e) => {
                tracing::warn!(chunk_index, error = %e, "cached answer no longer validates; calling again")
            }
        }
    }

    let mut last_error = String::new();
    let mut last_answer = None;
    for attempt in 0..=opts.validation_retries {
        let (reply, latency_ms) = {
            // The semaphore is never closed, so acquiring only fails if it were.
            let _permit = permits
                .calls
                .acquire()
                .await
                .map_err(|e| fail(format!("concurrency limiter closed: {e}")))?;
            timed(backend.call(&call)).await
        };
        let mut record = CallRecord {
            chunk_index,
            attempt,
            http_requests: 0,
            latency_ms,
            tokens: Default::default(),
            images: n_images,
            image_bytes,
            request_bytes: 0,
            status: CallStatus::Failed,
        };
        let reply = match reply {
            Ok(r) => r,
            Err(e) => {
                record.http_requests = e.http_requests();
                calls.push(record);
                return Err(ChunkFailure {
                    reason: format!("{} call failed: {e}", backend.name()),
                    last_answer,
                });
            }
        };
        record.http_requests = reply.http_requests;
        record.tokens =
            reply.tokens.completed(rule.images_tokens(&call.image_sizes), text_tokens_of(&call), &reply.text);
        record.request_bytes = reply.request_bytes;
        match parse_chunk_answer(&reply.text, &ctx) {
            Ok(graph) => {
                record.status = CallStatus::Ok;
                let record_tokens = record.tokens;
                calls.push(record);
                if let (Some(cache), Some(key)) = (cache, key.as_deref()) {
                    let entry = CacheEntry {
                        format: CACHE_FORMAT.into(),
                        version: CACHE_VERSION,
                        backend: backend.name().to_owned(),
                        model: backend.model().to_owned(),
                        prompt_version: template.version.to_owned(),
                        answer: reply.text,
                        tokens: record_tokens,
                    };
                    if let Err(e) = cache.put(key, &entry) {
                        tracing::warn!(chunk_index, error = %e, "cannot write cache entry");
                    }
                }
                return Ok(graph);
            }
            Err(e @ (Error::AnswerInvalid(_) | Error::AnswerNotJson(_))) => {
                record.status = CallStatus::InvalidAnswer;
                calls.push(record);
                last_error = e.to_string();
                tracing::warn!(chunk_index, attempt, error = %last_error, "invalid answer");
                let message = retry_feedback_prompt(&last_error).map_err(|e| fail(e.to_string()))?;
                call.feedback = Some(Feedback { previous_answer: reply.text.clone(), message });
                last_answer = Some(reply.text);
            }
            Err(e) => {
                calls.push(record);
                return Err(fail(e.to_string()));
            }
        }
    }
    Err(ChunkFailure {
        reason: format!("invalid answer after {} attempts: {last_error}", opts.validation_retries + 1),
        last_answer,
    })
}

/// The image-token rule of a run: the configured one, else the backend's and model's.
fn token_rule(backend: &dyn VlmBackend, opts: &RunOptions) -> ImageTokenRule {
    opts.image_token_rule.unwrap_or_else(|| {
        let (lo, hi) = match backend.box_convention() {
            zing3d_scene2d::BoxConvention::XyxyAbsolute {
                resize: zing3d_scene2d::ModelResize::QwenSmartResize { min_pixels, max_pixels, .. },
            } => (min_pixels, max_pixels),
            _ => (zing3d_scene2d::QWEN25_MIN_PIXELS, zing3d_scene2d::QWEN25_MAX_PIXELS),
        };
        ImageTokenRule::for_model(backend.name(), backend.model(), lo, hi)
    })
}

/// Estimated text tokens of a call: the prompt, one caption per frame (`Frame i (name):`, as the
/// network backends write them), the response schema, and the retry's turns.
fn text_tokens_of(call: &VlmCall) -> u64 {
    let captions: u64 =
        call.frame_names.iter().enumerate().map(|(i, n)| text_tokens(&format!("Frame {i} ({n}):"))).sum();
    let schema = call.response_schema.as_ref().map_or(0, |s| text_tokens(&s.to_string()));
    let feedback =
        call.feedback.as_ref().map_or(0, |f| text_tokens(&f.previous_answer) + text_tokens(&f.message));
    text_tokens(&call.prompt) + captions + schema + feedback
}
