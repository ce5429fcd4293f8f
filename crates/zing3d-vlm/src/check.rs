//! `vlm-check`: one tiny real request, and a diagnosis when it fails.

use std::sync::Arc;

use image::RgbImage;
use serde::Serialize;

use crate::backend::{ChunkFrame, VlmBackend, VlmCall, VlmReply};
use crate::config::{BackendKind, ResolvedVlmConfig};
use crate::encode::{ImageEncodeConfig, encode_frames};
use crate::error::{Error, Result};
use crate::usage::TokenUsage;

/// Side of the test image sent by the check, in pixels.
const CHECK_IMAGE_SIDE_PX: u32 = 32;
/// Request timeout of the check, in seconds (the configured one if shorter).
const CHECK_TIMEOUT_S: f64 = 60.0;

/// Why a check failed.
#[derive(Debug, Clone, PartialEq, Eq, Serialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum Diagnosis {
    /// No API key where one is needed.
    NoKey {
        /// Where the key is expected.
        env_var: String,
    },
    /// The server rejected the key (401, 403, or Gemini's 400 `API_KEY_INVALID`).
    BadKey {
        /// HTTP status.
        status: u16,
        /// Server message (redacted).
        detail: String,
    },
    /// The server could not be reached or timed out.
    Unreachable {
        /// Base URL tried.
        base_url: String,
        /// Transport message.
        detail: String,
    },
    /// The server does not know the model (404).
    WrongModel {
        /// Model asked for.
        model: String,
        /// Server message.
        detail: String,
    },
    /// Anything else.
    Other {
        /// What happened.
        detail: String,
    },
}

impl std::fmt::Display for Diagnosis {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Self::NoKey { env_var } => write!(f, "no API key: set {env_var} or api_key in the config file"),
            Self::BadKey { status, detail } => {
                write!(f, "the server rejected the API key (HTTP {status}): {detail}")
            }
            Self::Unreachable { base_url, detail } => write!(f, "cannot reach {base_url}: {detail}"),
            Self::WrongModel { model, detail } => {
                write!(f, "the server does not know model `{model}`: {detail}")
            }
            Self::Other { detail } => write!(f, "{detail}"),
        }
    }
}

/// Result of a check.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct CheckReport {
    /// Backend name.
    pub backend: String,
    /// Model.
    pub model: String,
    /// Base URL (network backends).
    pub base_url: String,
    /// Latency of the request, in milliseconds.
    pub latency_ms: f64,
    /// Token counts (on success).
    pub tokens: TokenUsage,
    /// Start of the answer (on success).
    pub answer_excerpt: Option<String>,
    /// `None` on success.
    pub diagnosis: Option<Diagnosis>,
}

impl CheckReport {
    /// True when the request succeeded.
    #[must_use]
    pub fn ok(&self) -> bool {
        self.diagnosis.is_none()
    }
}

/// Sends one tiny request (a 32x32 grey image and a one-line prompt) with the resolved settings,
/// without retries beyond one, and reports model, latency and tokens or a [`Diagnosis`].
///
/// # Panics
/// When called from inside an async runtime (it blocks on its own).
#[must_use]
pub fn vlm_check(cfg: &ResolvedVlmConfig) -> CheckReport {
    let mut report = CheckReport {
        backend: cfg.backend.name().to_owned(),
        model: cfg.model.clone(),
        base_url: match cfg.backend {
            BackendKind::Replay(_) | BackendKind::Sim => String::new(),
            _ => cfg.base_url.clone(),
        },
        latency_ms: 0.0,
        tokens: TokenUsage::default(),
        answer_excerpt: None,
        diagnosis: None,
    };
    let mut quick = cfg.clone();
    quick.settings.transport.max_retries = quick.settings.transport.max_retries.min(1);
    quick.settings.transport.request_timeout_s =
        quick.settings.transport.request_timeout_s.min(CHECK_TIMEOUT_S);
    let backend = match crate::build_backend(&quick) {
        Ok(b) => b,
        Err(e) => {
            report.diagnosis = Some(diagnose(&e, cfg));
            return report;
        }
    };
    let frame = ChunkFrame {
        name: "check".into(),
        image: Arc::new(RgbImage::from_pixel(
            CHECK_IMAGE_SIDE_PX,
            CHECK_IMAGE_SIDE_PX,
            image::Rgb([128, 128, 128]),
        )),
    };
    let images = match encode_frames(&[frame], &ImageEncodeConfig::default()) {
        Ok(i) => i,
        Err(e) => {
            report.diagnosis = Some(diagnose(&e, cfg));
            return report;
        }
    };
    let call = VlmCall {
        chunk_index: 0,
        frame_names: vec!["check".into()],
        prompt: "What colour is this image? Answer in one word.".into(),
        image_sizes: images.iter().map(|i| i.sizes).collect(),
        images,
        response_schema: None,
        feedback: None,
    };
    let (reply, latency_ms) = match crate::exec::block_on(crate::transport_config::timed(backend.call(&call)))
    {
        Ok(r) => r,
        Err(e) => {
            report.diagnosis = Some(Diagnosis::Other { detail: e.to_string() });
            return report;
        }
    };
    report.latency_ms = latency_ms;
    match reply {
        Ok(r) => {
            report.tokens = r.tokens;
            report.answer_excerpt = Some(r.text.chars().take(80).collect());
        }
        Err(e) => report.diagnosis = Some(diagnose(&e, cfg)),
    }
    report
}

fn diagnose(e: &Error, cfg: &ResolvedVlmConfig) -> Diagnosis {
    match e {
        Error::MissingApiKey { env_var, .. } => Diagnosis::NoKey { env_var: env_var.clone() },
        Error::Http { status: 401 | 403, body, .. } if cfg.api_key.is_none() => {
            let _ = body;
            Diagnosis::NoKey { env_var: cfg.api_key_env.to_owned() }
        }
        Error::Http { status: status @ (401 | 403), body, .. } => {
            Diagnosis::BadKey { status: *status, detail: body.clone() }
        }
        Error::Http { status: 400, body, .. }
            if body.contains("API_KEY_INVALID") || body.contains("API key not valid") =>
        {
            Diagnosis::BadKey { status: 400, detail: body.clone() }
        }
        Error::Http { status: 404, body, .. } => {
            Diagnosis::WrongModel { model: cfg.model.clone(), detail: body.clone() }
        }
        Error::Unreachable { detail, .. } | Error::Timeout { detail, .. } => {
            Diagnosis::Unreachable { base_url: cfg.base_url.clone(), detail: detail.clone() }
        }
        other => Diagnosis::Other { detail: other.to_string() },
    }
}

/// Sends one text-only prompt (no images) and waits for the reply: for calls that are not about a
/// chunk, such as a task-pruning query. Retries and timeouts are the backend's transport settings.
/// Returns the reply and its latency in milliseconds.
///
/// # Errors
/// [`Error::Runtime`] when the async runtime cannot start; the backend's error otherwise.
pub fn call_text(
    backend: &dyn VlmBackend,
    prompt: &str,
    schema: Option<&serde_json::Value>,
) -> Result<(VlmReply, f64)> {
    let call = text_call(prompt, schema);
    let (reply, ms) = crate::exec::block_on(crate::transport_config::timed(backend.call(&call)))?;
    Ok((reply?, ms))
}

fn text_call(prompt: &str, schema: Option<&serde_json::Value>) -> VlmCall {
    VlmCall {
        chunk_index: 0,
        frame_names: Vec::new(),
        prompt: prompt.to_string(),
        images: Vec::new(),
        image_sizes: Vec::new(),
        response_schema: schema.cloned(),
        feedback: None,
    }
}

/// The [`crate::AnswerCache`] key of a text-only call, as [`call_text`] makes it.
pub fn text_call_key(
    backend: &dyn VlmBackend,
    prompt_version: &str,
    prompt: &str,
    schema: Option<&serde_json::Value>,
) -> String {
    crate::AnswerCache::key(backend, prompt_version, &text_call(prompt, schema))
}
