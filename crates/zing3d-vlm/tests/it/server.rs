//! An in-process HTTP server that checks requests as the Gemini and OpenAI APIs document them and
//! answers in their real response shapes.

use std::collections::HashMap;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::{Arc, Mutex};
use std::time::Duration;

use axum::body::Bytes;
use axum::http::{HeaderMap, StatusCode, Uri};
use axum::response::{IntoResponse, Response};
use base64::Engine as _;
use serde_json::{Value, json};

/// Which API the server plays.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Api {
    Gemini,
    OpenAi,
}

/// A request as received.
#[derive(Debug, Clone)]
pub struct Recorded {
    pub path: String,
    pub headers: HashMap<String, String>,
    pub body: Value,
    /// All text parts, concatenated (prompt, frame labels, feedback).
    pub text: String,
    /// Frame names found in the "Frame i (name):" labels.
    pub frame_names: Vec<String>,
    /// Width and height of each image the request carries, as decoded from its JPEG.
    pub image_sizes: Vec<(u32, u32)>,
    /// 0-based number of this request on the server.
    pub seq: usize,
}

/// What the server answers.
#[derive(Debug, Clone)]
pub struct MockReply {
    pub status: u16,
    pub headers: Vec<(String, String)>,
    pub body: String,
    pub delay: Duration,
}

impl MockReply {
    pub fn ok(api: Api, answer: &str) -> Self {
        let body = match api {
            Api::Gemini => json!({
                "candidates": [{"content": {"role": "model", "parts": [{"text": answer}]}, "finishReason": "STOP", "index": 0}],
                "usageMetadata": {"promptTokenCount": 1000, "candidatesTokenCount": 200, "totalTokenCount": 1200},
                "modelVersion": "gemini-2.5-flash"
            }),
            Api::OpenAi => json!({
                "id": "chatcmpl-1", "object": "chat.completion", "model": "m",
                "choices": [{"index": 0, "message": {"role": "assistant", "content": answer}, "finish_reason": "stop"}],
                "usage": {"prompt_tokens": 900, "completion_tokens": 150, "total_tokens": 1050}
            }),
        };
        Self { status: 200, headers: Vec::new(), body: body.to_string(), delay: Duration::ZERO }
    }

    pub fn status(status: u16, body: &str) -> Self {
        Self {
            status,
            headers: Vec::new(),
            body: json!({"error": {"code": status, "message": body}}).to_string(),
            delay: Duration::ZERO,
        }
    }

    pub fn with_header(mut self, k: &str, v: &str) -> Self {
        self.headers.push((k.into(), v.into()));
        self
    }

    pub fn delayed(mut self, d: Duration) -> Self {
        self.delay = d;
        self
    }
}

type Responder = dyn Fn(&Recorded) -> MockReply + Send + Sync;

struct State {
    api: Api,
    model: String,
    key: Option<String>,
    expect_schema: bool,
    decode_images: bool,
    responder: Box<Responder>,
    requests: Mutex<Vec<Recorded>>,
    violations: Mutex<Vec<String>>,
    seq: AtomicUsize,
    in_flight: AtomicUsize,
    max_in_flight: AtomicUsize,
}

/// The running server; stops when dropped.
pub struct MockServer {
    pub base_url: String,
    state: Arc<State>,
    shutdown: Option<tokio::sync::oneshot::Sender<()>>,
    thread: Option<std::thread::JoinHandle<()>>,
}

pub struct ServerSpec {
    pub api: Api,
    pub model: String,
    pub key: Option<String>,
    pub expect_schema: bool,
    /// Decode every image (off in the benchmark, where the server must only wait).
    pub decode_images: bool,
}

impl ServerSpec {
    pub fn gemini(key: &str) -> Self {
        Self {
            api: Api::Gemini,
            model: "gemini-2.5-flash".into(),
            key: Some(key.into()),
            expect_schema: true,
            decode_images: true,
        }
    }

    pub fn openai(model: &str, key: Option<&str>) -> Self {
        Self {
            api: Api::OpenAi,
            model: model.into(),
            key: key.map(Into::into),
            expect_schema: true,
            decode_images: true,
        }
    }
}

impl MockServer {
    pub fn start(
        spec: ServerSpec,
        responder: impl Fn(&Recorded) -> MockReply + Send + Sync + 'static,
    ) -> Self {
        let state = Arc::new(State {
            api: spec.api,
            model: spec.model,
            key: spec.key,
            expect_schema: spec.expect_schema,
            decode_images: spec.decode_images,
            responder: Box::new(responder),
            requests: Mutex::new(Vec::new()),
            violations: Mutex::new(Vec::new()),
            seq: AtomicUsize::new(0),
            in_flight: AtomicUsize::new(0),
            max_in_flight: AtomicUsize::new(0),
        });
        let (addr_tx, addr_rx) = std::sync::mpsc::channel();
        let (shutdown_tx, shutdown_rx) = tokio::sync::oneshot::channel::<()>();
        let st = Arc::clone(&state);
        let thread = std::thread::spawn(move || {
            let rt =
                tokio::runtime::Builder::new_multi_thread().worker_threads(2).enable_all().build().unwrap();
            rt.block_on(async move {
                let listener = tokio::net::TcpListener::bind("127.0.0.1:0").await.unwrap();
                addr_tx.send(listener.local_addr().unwrap()).unwrap();
                let app = axum::Router::new().fallback(move |uri: Uri, headers: HeaderMap, body: Bytes| {
                    let st = Arc::clone(&st);
                    async move { handle(st, uri, headers, body).await }
                });
                axum::serve(listener, app)
                    .with_graceful_shutdown(async move {
                        let _ = shutdown_rx.await;
                    })
                    .await
                    .unwrap();
            });
        });
        let addr = addr_rx.recv().unwrap();
        let base_url = match spec.api {
            Api::Gemini => format!("http://{addr}"),
            Api::OpenAi => format!("http://{addr}/v1"),
        };
        Self { base_url, state, shutdown: Some(shutdown_tx), thread: Some(thread) }
    }

    pub fn requests(&self) -> Vec<Recorded> {
        self.state.requests.lock().unwrap().clone()
    }

    pub fn num_requests(&self) -> usize {
        self.state.requests.lock().unwrap().len()
    }

    pub fn max_in_flight(&self) -> usize {
        self.state.max_in_flight.load(Ordering::SeqCst)
    }

    /// Panics with every protocol violation seen.
    pub fn assert_no_violations(&self) {
        let v = self.state.violations.lock().unwrap();
        assert!(v.is_empty(), "protocol violations:\n{}", v.join("\n"));
    }
}

impl Drop for MockServer {
    fn drop(&mut self) {
        if let Some(tx) = self.shutdown.take() {
            let _ = tx.send(());
        }
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}

struct InFlight<'a>(&'a State);

impl Drop for InFlight<'_> {
    fn drop(&mut self) {
        self.0.in_flight.fetch_sub(1, Ordering::SeqCst);
    }
}

async fn handle(st: Arc<State>, uri: Uri, headers: HeaderMap, body: Bytes) -> Response {
    let now = st.in_flight.fetch_add(1, Ordering::SeqCst) + 1;
    st.max_in_flight.fetch_max(now, Ordering::SeqCst);
    let _guard = InFlight(&st);
    let seq = st.seq.fetch_add(1, Ordering::SeqCst);
    let headers: HashMap<String, String> = headers
        .iter()
        .map(|(k, v)| (k.as_str().to_ascii_lowercase(), v.to_str().unwrap_or("").to_owned()))
        .collect();
    let body: Value = match serde_json::from_slice(&body) {
        Ok(v) => v,
        Err(e) => {
            st.violations.lock().unwrap().push(format!("request {seq}: body is not JSON: {e}"));
            Value::Null
        }
    };
    let mut violations = Vec::new();
    let (text, frame_names) = match st.api {
        Api::Gemini => check_gemini(&st, uri.path(), &headers, &body, &mut violations),
        Api::OpenAi => check_openai(&st, uri.path(), &headers, &body, &mut violations),
    };
    st.violations.lock().unwrap().extend(violations.into_iter().map(|v| format!("request {seq}: {v}")));
    let image_sizes = image_sizes_of(st.api, &body);
    let rec = Recorded { path: uri.path().to_owned(), headers, body, text, frame_names, image_sizes, seq };
    st.requests.lock().unwrap().push(rec.clone());
    let reply = (st.responder)(&rec);
    if !reply.delay.is_zero() {
        tokio::time::sleep(reply.delay).await;
    }
    let mut resp =
        (StatusCode::from_u16(reply.status).unwrap(), [("content-type", "application/json")], reply.body)
            .into_response();
    for (k, v) in reply.headers {
        resp.headers_mut().insert(
            axum::http::HeaderName::from_bytes(k.as_bytes()).unwrap(),
            axum::http::HeaderValue::from_str(&v).unwrap(),
        );
    }
    resp
}

fn check_jpeg(decode: bool, b64: &str, what: &str, violations: &mut Vec<String>) {
    if !decode {
        return;
    }
    match base64::engine::general_purpose::STANDARD.decode(b64) {
        Ok(bytes) => {
            if let Err(e) = image::load_from_memory_with_format(&bytes, image::ImageFormat::Jpeg) {
                violations.push(format!("{what}: not a decodable JPEG: {e}"));
            }
        }
        Err(e) => violations.push(format!("{what}: not base64: {e}")),
    }
}

/// The sizes of the request's images, in order (images that do not decode are left out: the checks
/// report them).
fn image_sizes_of(api: Api, body: &Value) -> Vec<(u32, u32)> {
    let b64s: Vec<&str> = match api {
        Api::Gemini => body["contents"][0]["parts"]
            .as_array()
            .map(|parts| parts.iter().filter_map(|p| p["inline_data"]["data"].as_str()).collect())
            .unwrap_or_default(),
        Api::OpenAi => body["messages"][0]["content"]
            .as_array()
            .map(|parts| {
                parts
                    .iter()
                    .filter_map(|p| p["image_url"]["url"].as_str())
                    .filter_map(|u| u.split_once("base64,").map(|(_, d)| d))
                    .collect()
            })
            .unwrap_or_default(),
    };
    b64s.iter()
        .filter_map(|d| base64::engine::general_purpose::STANDARD.decode(d).ok())
        .filter_map(|bytes| image::load_from_memory(&bytes).ok())
        .map(|img| (img.width(), img.height()))
        .collect()
}

fn frame_names_of(text: &str) -> Vec<String> {
    text.split("Frame ")
        .skip(1)
        .filter_map(|s| {
            let open = s.find('(')?;
            let close = s.find("):")?;
            (open < close).then(|| s[open + 1..close].to_owned())
        })
        .collect()
}

fn check_gemini(
    st: &State,
    path: &str,
    headers: &HashMap<String, String>,
    body: &Value,
    v: &mut Vec<String>,
) -> (String, Vec<String>) {
    let expected = format!("/v1beta/models/{}:generateContent", st.model);
    if path != expected {
        v.push(format!("path {path}, expected {expected}"));
    }
    match (&st.key, headers.get("x-goog-api-key")) {
        (Some(k), Some(h)) if h == k => {}
        (Some(_), h) => v.push(format!("x-goog-api-key header wrong: {h:?}")),
        (None, _) => {}
    }
    if headers.contains_key("authorization") {
        v.push("gemini request has an Authorization header".into());
    }
    if path.contains("key=") {
        v.push("API key in the URL".into());
    }
    if headers.get("content-type").map(String::as_str) != Some("application/json") {
        v.push("content-type is not application/json".into());
    }
    let mut text = String::new();
    let Some(contents) = body["contents"].as_array() else {
        v.push("no contents array".into());
        return (text, Vec::new());
    };
    if contents.first().and_then(|c| c["role"].as_str()) != Some("user") {
        v.push("contents[0].role is not user".into());
    }
    for (ci, c) in contents.iter().enumerate() {
        let role = c["role"].as_str().unwrap_or("");
        if role != "user" && role != "model" {
            v.push(format!("contents[{ci}].role {role:?}"));
        }
        let Some(parts) = c["parts"].as_array() else {
            v.push(format!("contents[{ci}].parts is not an array"));
            continue;
        };
        for (pi, p) in parts.iter().enumerate() {
            if let Some(t) = p["text"].as_str() {
                text.push_str(t);
                text.push('\n');
            } else if let Some(d) = p.get("inline_data") {
                if d["mime_type"] != "image/jpeg" {
                    v.push(format!("contents[{ci}].parts[{pi}].inline_data.mime_type {}", d["mime_type"]));
                }
                check_jpeg(
                    st.decode_images,
                    d["data"].as_str().unwrap_or(""),
                    &format!("contents[{ci}].parts[{pi}]"),
                    v,
                );
            } else {
                v.push(format!("contents[{ci}].parts[{pi}] has neither text nor inline_data"));
            }
        }
    }
    let gc = &body["generationConfig"];
    if st.expect_schema {
        if gc["responseMimeType"] != "application/json" {
            v.push("generationConfig.responseMimeType is not application/json".into());
        }
        if !gc["responseJsonSchema"].is_object() && !gc["responseSchema"].is_object() {
            v.push("no response schema".into());
        }
    }
    if !gc["temperature"].is_number() {
        v.push("no generationConfig.temperature".into());
    }
    let names = frame_names_of(&text);
    (text, names)
}

fn check_openai(
    st: &State,
    path: &str,
    headers: &HashMap<String, String>,
    body: &Value,
    v: &mut Vec<String>,
) -> (String, Vec<String>) {
    if path != "/v1/chat/completions" {
        v.push(format!("path {path}, expected /v1/chat/completions"));
    }
    match (&st.key, headers.get("authorization")) {
        (Some(k), Some(h)) if *h == format!("Bearer {k}") => {}
        (Some(_), h) => v.push(format!("authorization header wrong: {h:?}")),
        (None, Some(h)) => v.push(format!("authorization header sent without a key: {h}")),
        (None, None) => {}
    }
    if body["model"] != st.model.as_str() {
        v.push(format!("model {}, expected {}", body["model"], st.model));
    }
    let mut text = String::new();
    let Some(messages) = body["messages"].as_array() else {
        v.push("no messages array".into());
        return (text, Vec::new());
    };
    for (mi, m) in messages.iter().enumerate() {
        let role = m["role"].as_str().unwrap_or("");
        if !["user", "assistant", "system"].contains(&role) {
            v.push(format!("messages[{mi}].role {role:?}"));
        }
        match &m["content"] {
            Value::String(s) => {
                text.push_str(s);
                text.push('\n');
            }
            Value::Array(parts) => {
                for (pi, p) in parts.iter().enumerate() {
                    match p["type"].as_str() {
                        Some("text") => {
                            text.push_str(p["text"].as_str().unwrap_or(""));
                            text.push('\n');
                        }
                        Some("image_url") => {
                            let url = p["image_url"]["url"].as_str().unwrap_or("");
                            match url.strip_prefix("data:image/jpeg;base64,") {
                                Some(b64) => check_jpeg(
                                    st.decode_images,
                                    b64,
                                    &format!("messages[{mi}].content[{pi}]"),
                                    v,
                                ),
                                None => {
                                    v.push(format!("messages[{mi}].content[{pi}] is not a JPEG data URL"))
                                }
                            }
                        }
                        other => v.push(format!("messages[{mi}].content[{pi}].type {other:?}")),
                    }
                }
            }
            other => v.push(format!("messages[{mi}].content is {other}")),
        }
    }
    if st.expect_schema {
        let rf = &body["response_format"];
        if rf["type"] != "json_schema"
            || !rf["json_schema"]["schema"].is_object()
            || !rf["json_schema"]["name"].is_string()
        {
            v.push(format!("response_format is not a json_schema: {rf}"));
        }
    }
    if !(body["max_tokens"].is_number() || body["max_completion_tokens"].is_number()) {
        v.push("no max_tokens".into());
    }
    let names = frame_names_of(&text);
    (text, names)
}
