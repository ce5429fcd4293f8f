//! OpenAI-compatible backend (`/chat/completions`): OpenAI, vLLM, Ollama, llama.cpp's server,
//! LM Studio.
//!
//! Request: `POST {base}/chat/completions`, `Authorization: Bearer <key>` only when a key is set
//! (local servers need none). One user message holds the prompt and, per frame, a text part naming
//! it and an `image_url` part with a `data:image/jpeg;base64,...` URL. `response_format` is
//! `{"type": "json_schema", "json_schema": {"name", "schema", "strict": true}}`. The answer-length
//! field is `max_completion_tokens` for api.openai.com (its newer models reject `max_tokens`) and
//! `max_tokens` elsewhere (what local servers read). The validation retry adds the previous answer
//! as an `assistant` message and the feedback as a `user` message.
//!
//! Response: `choices[0].message.content`; tokens from `usage.prompt_tokens` /
//! `usage.completion_tokens`.

use base64::Engine as _;
use serde_json::{Value, json};

use crate::backend::{BoxFuture, VlmBackend, VlmCall, VlmReply};
use crate::config::ApiKey;
use crate::error::{Error, Result};
use crate::transport::HttpTransport;
use crate::transport_config::TransportConfig;
use crate::usage::TokenUsage;
use zing3d_scene2d::BoxConvention;

/// Settings of the OpenAI-compatible backend.
#[derive(Debug, Clone)]
pub struct OpenAiSettings {
    /// Base URL including the version path, e.g. `https://api.openai.com/v1` or
    /// `http://localhost:8000/v1`.
    pub base_url: String,
    /// Model name as the server knows it.
    pub model: String,
    /// API key, optional.
    pub api_key: Option<ApiKey>,
    /// Sampling temperature.
    pub temperature: f32,
    /// Most answer tokens.
    pub max_output_tokens: u32,
    /// Box convention of the model.
    pub box_convention: BoxConvention,
    /// Send the schema as `response_format`.
    pub structured_output: bool,
    /// Transport settings.
    pub transport: TransportConfig,
}

/// The OpenAI-compatible backend.
#[derive(Debug)]
pub struct OpenAiBackend {
    settings: OpenAiSettings,
    transport: HttpTransport,
    url: String,
    auth_header: Option<String>,
}

impl OpenAiBackend {
    /// Creates the backend.
    ///
    /// # Errors
    /// [`Error::Config`] when the transport cannot be built.
    pub fn new(settings: OpenAiSettings) -> Result<Self> {
        let secrets = settings.api_key.iter().map(|k| k.expose().to_owned()).collect();
        let transport = HttpTransport::new("openai", settings.transport.clone(), secrets)?;
        let url = format!("{}/chat/completions", settings.base_url.trim_end_matches('/'));
        let auth_header = settings.api_key.as_ref().map(|k| format!("Bearer {}", k.expose()));
        Ok(Self { settings, transport, url, auth_header })
    }

    /// The request body for a call (public for tests and debugging; contains no key).
    #[must_use]
    pub fn request_body(&self, call: &VlmCall) -> Value {
        let b64 = base64::engine::general_purpose::STANDARD;
        let mut content = vec![json!({"type": "text", "text": call.prompt})];
        for (i, img) in call.images.iter().enumerate() {
            content.push(json!({"type": "text", "text": format!("Frame {i} ({}):", img.name)}));
            content.push(json!({"type": "image_url", "image_url": {
                "url": format!("data:image/jpeg;base64,{}", b64.encode(img.jpeg.as_slice()))
            }}));
        }
        let mut messages = vec![json!({"role": "user", "content": content})];
        if let Some(fb) = &call.feedback {
            messages.push(json!({"role": "assistant", "content": fb.previous_answer}));
            messages.push(json!({"role": "user", "content": fb.message}));
        }
        let mut body = json!({
            "model": self.settings.model,
            "messages": messages,
            "temperature": self.settings.temperature,
        });
        let length_key = if self.settings.base_url.contains("api.openai.com") {
            "max_completion_tokens"
        } else {
            "max_tokens"
        };
        body[length_key] = json!(self.settings.max_output_tokens);
        if let Some(schema) = call.response_schema.as_ref().filter(|_| self.settings.structured_output) {
            // The schema's title names it (a chunk's answer has none: `scene_graph_2d`).
            let name = schema.get("title").and_then(serde_json::Value::as_str).unwrap_or("scene_graph_2d");
            body["response_format"] = json!({
                "type": "json_schema",
                "json_schema": {"name": name, "schema": schema, "strict": true}
            });
        }
        body
    }

    async fn call_inner(&self, call: &VlmCall) -> Result<VlmReply> {
        let body = serde_json::to_vec(&self.request_body(call)).map_err(|e| Error::BadResponse {
            backend: "openai".into(),
            detail: format!("cannot serialize request: {e}"),
            requests: 0,
        })?;
        let request_bytes = body.len();
        let headers: Vec<(&str, &str)> =
            self.auth_header.as_deref().map(|h| ("authorization", h)).into_iter().collect();
        let resp = self.transport.post_json(&self.url, &headers, body).await?;
        let (text, tokens) = parse_response(&resp.body)
            .map_err(|e| self.transport.redact_error(e.with_requests(resp.http_requests)))?;
        // What the provider says goes on into caches, reports and errors: no key in it.
        let text = self.transport.redact(&text);
        Ok(VlmReply { text, tokens, http_requests: resp.http_requests, request_bytes })
    }
}

/// Extracts the answer text and token counts from a chat-completions response.
///
/// # Errors
/// [`Error::BadResponse`] when there is no message content (e.g. a refusal).
pub fn parse_response(body: &Value) -> Result<(String, TokenUsage)> {
    let usage = &body["usage"];
    let tokens = TokenUsage {
        input_tokens: usage["prompt_tokens"].as_u64().unwrap_or(0),
        output_tokens: usage["completion_tokens"].as_u64().unwrap_or(0),
        thinking_tokens: usage["completion_tokens_details"]["reasoning_tokens"].as_u64().unwrap_or(0),
        // Chat completions report no per-modality split: the runner estimates it.
        ..TokenUsage::default()
    };
    let message = &body["choices"][0]["message"];
    match message["content"].as_str() {
        Some(text) if !text.trim().is_empty() => {
            if body["choices"][0]["finish_reason"].as_str() == Some("length") {
                tracing::warn!("openai answer hit the token limit; it may be truncated");
            }
            Ok((text.to_owned(), tokens))
        }
        _ => {
            let why = message["refusal"]
                .as_str()
                .map_or_else(|| "no choices[0].message.content".to_owned(), |r| format!("refusal: {r}"));
            Err(Error::BadResponse { backend: "openai".into(), detail: why, requests: 1 })
        }
    }
}

impl VlmBackend for OpenAiBackend {
    fn name(&self) -> &str {
        "openai"
    }

    fn model(&self) -> &str {
        &self.settings.model
    }

    fn box_convention(&self) -> BoxConvention {
        self.settings.box_convention
    }

    fn settings_key(&self) -> String {
        format!(
            "base_url={};temperature={};max_output_tokens={};structured={}",
            self.settings.base_url,
            self.settings.temperature,
            self.settings.max_output_tokens,
            self.settings.structured_output
        )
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
        let body = json!({"choices": [{"index": 0, "message": {"role": "assistant", "content": "{}"}, "finish_reason": "stop"}],
                          "usage": {"prompt_tokens": 900, "completion_tokens": 40, "total_tokens": 940}});
        let (text, usage) = parse_response(&body).unwrap();
        assert_eq!(text, "{}");
        assert_eq!((usage.input_tokens, usage.output_tokens), (900, 40));
        let refusal = json!({"choices": [{"message": {"content": null, "refusal": "no"}}]});
        assert!(parse_response(&refusal).unwrap_err().to_string().contains("refusal"));
    }
}
