//! Google Gemini backend (`generateContent` REST API).
//!
//! Request: `POST {base}/v1beta/models/{model}:generateContent` with the key in the
//! `x-goog-api-key` header (never in the URL). The user turn holds, per frame, a text part naming
//! the frame and an `inline_data` part (`mime_type: image/jpeg`, base64 data), then the prompt.
//! `generationConfig` sets `responseMimeType: application/json`, `responseJsonSchema`,
//! `temperature`, `maxOutputTokens` and, when configured, `thinkingConfig.thinkingBudget`. The
//! validation retry adds the previous answer as a `model` turn and the feedback as a `user` turn.
//!
//! Response: the answer is the concatenated `text` of `candidates[0].content.parts` (thought parts
//! skipped); tokens come from `usageMetadata` (`promptTokenCount`, `candidatesTokenCount`,
//! `thoughtsTokenCount`, and the per-modality `promptTokensDetails`).

use base64::Engine as _;
use serde_json::{Value, json};

use crate::backend::{BoxFuture, VlmBackend, VlmCall, VlmReply};
use crate::config::ApiKey;
use crate::error::{Error, Result};
use crate::transport::HttpTransport;
use crate::transport_config::TransportConfig;
use crate::usage::TokenUsage;
use zing3d_scene2d::BoxConvention;

/// Settings of the Gemini backend.
#[derive(Debug, Clone)]
pub struct GeminiSettings {
    /// Base URL, e.g. `https://generativelanguage.googleapis.com`.
    pub base_url: String,
    /// Model, e.g. `gemini-2.5-flash`.
    pub model: String,
    /// API key (sent in `x-goog-api-key`).
    pub api_key: ApiKey,
    /// Sampling temperature.
    pub temperature: f32,
    /// Most answer tokens.
    pub max_output_tokens: u32,
    /// Thinking budget in tokens; `None` leaves the model default.
    pub thinking_budget: Option<i32>,
    /// Box convention (Gemini's by default).
    pub box_convention: BoxConvention,
    /// Ask for segmentation masks.
    pub masks: bool,
    /// Send the schema as structured output.
    pub structured_output: bool,
    /// Transport settings.
    pub transport: TransportConfig,
}

/// The Gemini backend.
#[derive(Debug)]
pub struct GeminiBackend {
    settings: GeminiSettings,
    transport: HttpTransport,
    url: String,
}

impl GeminiBackend {
    /// Creates the backend.
    ///
    /// # Errors
    /// [`Error::Config`] when the transport cannot be built.
    pub fn new(settings: GeminiSettings) -> Result<Self> {
        let transport = HttpTransport::new(
            "gemini",
            settings.transport.clone(),
            vec![settings.api_key.expose().to_owned()],
        )?;
        let url = format!(
            "{}/v1beta/models/{}:generateContent",
            settings.base_url.trim_end_matches('/'),
            settings.model.trim_start_matches("models/")
        );
        Ok(Self { settings, transport, url })
    }

    /// The request body for a call (public for tests and debugging; contains no key).
    #[must_use]
    pub fn request_body(&self, call: &VlmCall) -> Value {
        let b64 = base64::engine::general_purpose::STANDARD;
        let mut parts = Vec::with_capacity(call.images.len() * 2 + 1);
        for (i, img) in call.images.iter().enumerate() {
            parts.push(json!({"text": format!("Frame {i} ({}):", img.name)}));
            parts.push(
                json!({"inline_data": {"mime_type": "image/jpeg", "data": b64.encode(img.jpeg.as_slice())}}),
            );
        }
        parts.push(json!({"text": call.prompt}));
        let mut contents = vec![json!({"role": "user", "parts": parts})];
        if let Some(fb) = &call.feedback {
            contents.push(json!({"role": "model", "parts": [{"text": fb.previous_answer}]}));
            contents.push(json!({"role": "user", "parts": [{"text": fb.message}]}));
        }
        let mut generation = json!({
            "temperature": self.settings.temperature,
            "maxOutputTokens": self.settings.max_output_tokens,
        });
        if let Some(schema) = call.response_schema.as_ref().filter(|_| self.settings.structured_output) {
            generation["responseMimeType"] = json!("application/json");
            generation["responseJsonSchema"] = schema.clone();
        }
        if let Some(budget) = self.settings.thinking_budget {
            generation["thinkingConfig"] = json!({"thinkingBudget": budget});
        }
        json!({"contents": contents, "generationConfig": generation})
    }

    async fn call_inner(&self, call: &VlmCall) -> Result<VlmReply> {
        let body = serde_json::to_vec(&self.request_body(call)).map_err(|e| Error::BadResponse {
            backend: "gemini".into(),
            detail: format!("cannot serialize request: {e}"),
            requests: 0,
        })?;
        let request_bytes = body.len();
        let key = self.settings.api_key.expose();
        let resp = self.transport.post_json(&self.url, &[("x-goog-api-key", key)], body).await?;
        let (text, tokens) = parse_response(&resp.body)
            .map_err(|e| self.transport.redact_error(e.with_requests(resp.http_requests)))?;
        // What the provider says goes on into caches, reports and errors: no key in it.
        let text = self.transport.redact(&text);
        Ok(VlmReply { text, tokens, http_requests: resp.http_requests, request_bytes })
    }
}

/// Extracts the answer text and token counts from a `generateContent` response.
///
/// # Errors
/// [`Error::BadResponse`] when there is no candidate text (e.g. the prompt was blocked).
pub fn parse_response(body: &Value) -> Result<(String, TokenUsage)> {
    let bad = |detail: String| Error::BadResponse { backend: "gemini".into(), detail, requests: 1 };
    let usage = &body["usageMetadata"];
    // `promptTokensDetails`: the prompt's tokens per modality (`TEXT`, `IMAGE`, ...).
    let modality = |name: &str| -> u64 {
        usage["promptTokensDetails"].as_array().map_or(0, |details| {
            details
                .iter()
                .filter(|d| d["modality"].as_str() == Some(name))
                .filter_map(|d| d["tokenCount"].as_u64())
                .sum()
        })
    };
    let tokens = TokenUsage {
        input_tokens: usage["promptTokenCount"].as_u64().unwrap_or(0),
        output_tokens: usage["candidatesTokenCount"].as_u64().unwrap_or(0),
        thinking_tokens: usage["thoughtsTokenCount"].as_u64().unwrap_or(0),
        input_image_tokens: modality("IMAGE"),
        input_text_tokens: modality("TEXT"),
        estimated: false,
    };
    let Some(candidate) = body["candidates"].get(0) else {
        let reason =
            body["promptFeedback"]["blockReason"].as_str().unwrap_or("no candidates in the response");
        return Err(bad(format!("no answer: {reason}")));
    };
    let text: String = candidate["content"]["parts"]
        .as_array()
        .map(|parts| {
            parts
                .iter()
                .filter(|p| p["thought"].as_bool() != Some(true))
                .filter_map(|p| p["text"].as_str())
                .collect()
        })
        .unwrap_or_default();
    if text.trim().is_empty() {
        let reason = candidate["finishReason"].as_str().unwrap_or("unknown");
        return Err(bad(format!("empty answer (finishReason {reason})")));
    }
    if candidate["finishReason"].as_str() == Some("MAX_TOKENS") {
        tracing::warn!("gemini answer hit maxOutputTokens; it may be truncated");
    }
    Ok((text, tokens))
}

impl VlmBackend for GeminiBackend {
    fn name(&self) -> &str {
        "gemini"
    }

    fn model(&self) -> &str {
        &self.settings.model
    }

    fn box_convention(&self) -> BoxConvention {
        self.settings.box_convention
    }

    fn settings_key(&self) -> String {
        format!(
            "temperature={};max_output_tokens={};thinking_budget={:?};masks={};structured={}",
            self.settings.temperature,
            self.settings.max_output_tokens,
            self.settings.thinking_budget,
            self.settings.masks,
            self.settings.structured_output
        )
    }

    fn wants_masks(&self) -> bool {
        self.settings.masks
    }

    fn call<'a>(&'a self, call: &'a VlmCall) -> BoxFuture<'a, Result<VlmReply>> {
        Box::pin(self.call_inner(call))
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;

    #[test]
    fn response_text_and_usage() {
        let body = json!({
            "candidates": [{"content": {"role": "model", "parts": [
                {"text": "thinking...", "thought": true}, {"text": "{\"a\":"}, {"text": "1}"}]},
                "finishReason": "STOP"}],
            "usageMetadata": {"promptTokenCount": 1200, "candidatesTokenCount": 80, "thoughtsTokenCount": 5, "totalTokenCount": 1285}
        });
        let (text, usage) = parse_response(&body).unwrap();
        assert_eq!(text, "{\"a\":1}");
        assert_eq!(usage.input_tokens, 1200);
        assert_eq!(usage.output_tokens, 80);
        assert_eq!(usage.thinking_tokens, 5);
        assert_eq!((usage.input_image_tokens, usage.input_text_tokens), (0, 0));
        let with_details = json!({
            "candidates": [{"content": {"parts": [{"text": "{}"}]}}],
            "usageMetadata": {"promptTokenCount": 1400, "candidatesTokenCount": 9, "promptTokensDetails": [
                {"modality": "TEXT", "tokenCount": 110}, {"modality": "IMAGE", "tokenCount": 1290}]}
        });
        let (_, usage) = parse_response(&with_details).unwrap();
        assert_eq!(
            (usage.input_tokens, usage.input_image_tokens, usage.input_text_tokens),
            (1400, 1290, 110)
        );
        assert!(!usage.estimated);
        let blocked = json!({"promptFeedback": {"blockReason": "SAFETY"}});
        assert!(parse_response(&blocked).unwrap_err().to_string().contains("SAFETY"));
    }
}
