//! Routes and handlers. Every answer is JSON (exports and metrics excepted), one of the bodies of
//! [`crate::body`]; every error is an [`ApiError`].
//!
//! | route | what |
//! |---|---|
//! | `GET /` | the live viewer page |
//! | `GET /healthz` | liveness: `{"status": "ok"}` (no token needed) |
//! | `GET /metrics` | Prometheus text |
//! | `GET /api/v1/sessions` | every session's summary |
//! | `POST /api/v1/sessions` | a new session ([`SessionRequest`]) |
//! | `GET /api/v1/sessions/{id}` | a session's summary |
//! | `POST /api/v1/sessions/{id}/frames` | one frame, multipart ([`crate::frames`]) |
//! | `POST /api/v1/sessions/{id}/finish` | no more frames: map the last chunk |
//! | `GET /api/v1/sessions/{id}/graph` | the graph and its version (`?clouds=true` for the points) |
//! | `GET /api/v1/sessions/{id}/changes?since=V` | the net change since version V |
//! | `GET /api/v1/sessions/{id}/events` | Server-Sent Events: `change` and `progress` |
//! | `GET /api/v1/sessions/{id}/view-model` | what the viewer page draws |
//! | `POST /api/v1/sessions/{id}/query` | a navigation query ([`QueryRequest`]) |
//! | `GET /api/v1/sessions/{id}/export/{format}` | `json`, `graphml`, `node-link`, `dot`, `ply`, `mcap` (ROS 2 markers; `?frame_id=`) |
//! | `GET /api/v1/sessions/{id}/map` | the traversability map (ROS `map_server` YAML + PGM) |

use std::collections::HashMap;
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::sync::atomic::Ordering;

use axum::Json;
use axum::Router;
use axum::body::Bytes;
use axum::extract::{DefaultBodyLimit, Multipart, Path as UrlPath, Query, State};
use axum::http::{HeaderMap, HeaderValue, StatusCode, header};
use axum::response::{Html, IntoResponse, Response};
use axum::routing::{get, post};
use base64::Engine as _;
use serde::Deserialize;
use serde_json::value::RawValue;
use zing3d_geometry::PinholeIntrinsics;
use zing3d_geometry::nalgebra::Point3;
use zing3d_graph::{ExportFormat, ExportOptions, PlyOptions, SceneGraph};
use zing3d_query::{OccupancyMap, QueryOptions};

use crate::body::{GraphBody, Health, MapBody, RetryBody, SessionList, ViewModelBody};
use crate::error::ApiError;
use crate::frames::FrameParts;
use crate::session::{Session, SessionSpec, SessionState, Source};
use crate::{Service, ServiceLimits, guard};

/// Units per metre of 16-bit PNG depth when a session does not say (millimetres).
pub const DEFAULT_DEPTH_UNITS_PER_METRE: f32 = 1000.0;
/// Characters of a client's name (a session id, a field) quoted back in an error message.
const QUOTED_NAME_CHARS: usize = 64;
/// Characters of a client's dataset path quoted back in an error message.
pub(crate) const QUOTED_PATH_CHARS: usize = 128;
/// Characters of a client's query value quoted back in an error message.
const QUOTED_VALUE_CHARS: usize = 32;

/// The router of a service.
pub fn router(service: Arc<Service>) -> Router {
    let limits = service.config().limits;
    let frames = Router::new()
        .route("/api/v1/sessions/{id}/frames", post(post_frame))
        .layer(DefaultBodyLimit::max(limits.max_frame_bytes));
    let api = Router::new()
        .route("/", get(index))
        .route("/healthz", get(healthz))
        .route("/metrics", get(metrics))
        .route("/api/v1/sessions", get(list_sessions).post(create_session))
        .route("/api/v1/sessions/{id}", get(get_session).delete(delete_session))
        .route("/api/v1/sessions/{id}/finish", post(finish))
        .route("/api/v1/sessions/{id}/retry", post(retry))
        .route("/api/v1/sessions/{id}/graph", get(get_graph))
        .route("/api/v1/sessions/{id}/changes", get(get_changes))
        .route("/api/v1/sessions/{id}/events", get(crate::events::events))
        .route("/api/v1/sessions/{id}/view-model", get(view_model))
        .route("/api/v1/sessions/{id}/query", post(query))
        .route("/api/v1/sessions/{id}/export/{format}", get(export))
        .route("/api/v1/sessions/{id}/map", get(map))
        .layer(DefaultBodyLimit::max(limits.max_json_bytes));
    api.merge(frames)
        .fallback(|| async {
            ApiError::not_found("no such route; the API is under /api/v1 (see docs/serve.md)")
        })
        .layer(axum::middleware::from_fn_with_state(Arc::clone(&service), guard::read_body))
        .layer(axum::middleware::from_fn_with_state(Arc::clone(&service), guard::early_limit))
        .layer(axum::middleware::from_fn_with_state(Arc::clone(&service), guard::auth))
        .layer(axum::middleware::from_fn_with_state(Arc::clone(&service), guard::rate_limit))
        .layer(axum::middleware::from_fn_with_state(Arc::clone(&service), guard::same_site))
        .layer(axum::middleware::from_fn_with_state(Arc::clone(&service), guard::cors))
        .layer(axum::middleware::from_fn_with_state(Arc::clone(&service), guard::json_errors))
        .with_state(service)
}

pub(crate) type ApiResult<T> = Result<T, ApiError>;

/// Session ids are short and plain: anything else is not a session.
pub(crate) fn session_of(service: &Service, id: &str) -> ApiResult<Arc<Session>> {
    let max = service.config().limits.max_session_id_bytes;
    let plain =
        !id.is_empty() && id.len() <= max && id.bytes().all(|b| b.is_ascii_alphanumeric() || b == b'-');
    plain
        .then(|| service.session(id))
        .flatten()
        .ok_or_else(|| ApiError::not_found(format!("no session {:?}", clip(id, QUOTED_NAME_CHARS))))
}

/// A client's value, cut to `n` characters for an error message.
pub(crate) fn clip(s: &str, n: usize) -> String {
    s.chars().take(n).collect()
}

/// A JSON answer whose body text is already made (a graph's or the viewer's JSON).
fn raw(text: String) -> ApiResult<Box<RawValue>> {
    RawValue::from_string(text).map_err(|e| ApiError::internal(format!("the answer is not JSON: {e}")))
}

/// Runs blocking work (store, decoding, mapping) off the async threads.
pub(crate) async fn blocking<T: Send + 'static>(
    f: impl FnOnce() -> ApiResult<T> + Send + 'static,
) -> ApiResult<T> {
    tokio::task::spawn_blocking(f).await.map_err(|e| {
        tracing::error!("a request's work failed: {e}");
        ApiError::internal("the request's work failed; see the server's log")
    })?
}

async fn index() -> ApiResult<Html<String>> {
    let options =
        zing3d_viewer::LiveViewerOptions { title: Some("zing3d serve".into()), ..Default::default() };
    zing3d_viewer::live_viewer_html(&options).map(Html).map_err(|e| ApiError::internal(e.to_string()))
}

async fn healthz(State(service): State<Arc<Service>>) -> Json<Health> {
    Json(Health { status: "ok", version: env!("CARGO_PKG_VERSION"), sessions: service.sessions().len() })
}

async fn metrics(State(service): State<Arc<Service>>) -> Response {
    let mut r = service.metrics().render().into_response();
    r.headers_mut().insert(header::CONTENT_TYPE, HeaderValue::from_static("text/plain; version=0.0.4"));
    r
}

// A summary reads the frame counters, whose lock a frame's store write holds (an fsync): summaries
// are made on the blocking threads, never on the async ones.
async fn list_sessions(State(service): State<Arc<Service>>) -> ApiResult<Json<SessionList>> {
    let list = blocking(move || {
        Ok(SessionList { sessions: service.sessions().iter().map(|s| s.summary()).collect() })
    })
    .await?;
    Ok(Json(list))
}

async fn get_session(
    State(service): State<Arc<Service>>,
    UrlPath(id): UrlPath<String>,
) -> ApiResult<Response> {
    let s = session_of(&service, &id)?;
    let summary = blocking(move || Ok(s.summary())).await?;
    Ok(Json(summary).into_response())
}

async fn delete_session(
    State(service): State<Arc<Service>>,
    UrlPath(id): UrlPath<String>,
) -> ApiResult<Response> {
    let session = session_of(&service, &id)?;
    let svc = Arc::clone(&service);
    blocking(move || svc.delete_session(&session)).await?;
    Ok(StatusCode::NO_CONTENT.into_response())
}

/// The camera of a session that is posted frames.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct IntrinsicsRequest {
    /// Image width, pixels.
    pub width: u32,
    /// Image height, pixels.
    pub height: u32,
    /// Focal length x, pixels.
    pub fx: Option<f64>,
    /// Focal length y, pixels.
    pub fy: Option<f64>,
    /// Principal point x, pixels (default: the image centre, `(width - 1) / 2`).
    pub cx: Option<f64>,
    /// Principal point y, pixels (default: the image centre, `(height - 1) / 2`).
    pub cy: Option<f64>,
    /// Horizontal field of view, degrees (instead of fx, fy, cx, cy).
    pub hfov_deg: Option<f64>,
}

/// The VLM choices a session may make (the backend, its address and its key are the server's).
#[derive(Debug, Clone, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct VlmRequest {
    /// The model.
    pub model: Option<String>,
    /// Calls in flight.
    pub concurrency: Option<usize>,
}

/// `POST /api/v1/sessions`.
#[derive(Debug, Clone, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SessionRequest {
    /// A name for people.
    pub name: Option<String>,
    /// The camera (frames posted by the client).
    pub intrinsics: Option<IntrinsicsRequest>,
    /// A dataset folder under the server's `--datasets` root, relative to it.
    pub dataset: Option<String>,
    /// Frames per chunk (default 10).
    pub chunk_size: Option<usize>,
    /// Every n-th frame (default 1).
    pub stride: Option<usize>,
    /// Dataset sessions: the first frame.
    pub start: Option<usize>,
    /// Dataset sessions: stop before this frame.
    pub end: Option<usize>,
    /// Dataset sessions: at most this many frames.
    pub max_frames: Option<usize>,
    /// Units per metre of 16-bit PNG depth (default [`DEFAULT_DEPTH_UNITS_PER_METRE`], millimetres).
    pub depth_units_per_metre: Option<f32>,
    /// The world's up axis (default +Z for posted frames, the dataset's own for datasets).
    pub world_up: Option<[f64; 3]>,
    /// VLM choices.
    pub vlm: Option<VlmRequest>,
    /// Keep the images after their chunk was mapped (default false).
    pub keep_images: Option<bool>,
    /// Dataset sessions: frames per second to read at (default: as fast as the VLM takes them).
    pub rate_hz: Option<f64>,
    /// Dataset sessions of a ROS 2 bag: its topics, frames and synchronisation (each field optional,
    /// as `zing3d build`'s flags: `color_topic`, `depth_topic`, `camera_info_topic`, `world_frame`,
    /// `camera_frame`, `pose_topic`, `sync_tolerance_ms`, `camera_axes`).
    pub bag: Option<zing3d_datasets::BagOptions>,
    /// The id of a finished session whose graph this one continues as its next visit: both
    /// sequences in one world frame (`zing3d build --from`).
    pub continues: Option<String>,
    /// Frames of each chunk sent to the VLM: a positive count (chosen by coverage) or `"all"` (the
    /// default), as `zing3d build --frames-per-call`.
    pub frames_per_call: Option<serde_json::Value>,
}

fn spec_from_request(service: &Service, r: SessionRequest) -> ApiResult<SessionSpec> {
    let bad = |m: &str| ApiError::unprocessable(m);
    let limits = service.config().limits;
    let chunk_size = r.chunk_size.unwrap_or(zing3d_pipeline::DEFAULT_CHUNK_SIZE);
    if chunk_size == 0 || chunk_size > limits.max_chunk_size {
        return Err(bad(&format!("chunk_size must be 1 to {}", limits.max_chunk_size)));
    }
    let stride = r.stride.unwrap_or(1);
    if stride == 0 || stride > limits.max_stride {
        return Err(bad(&format!("stride must be 1 to {}", limits.max_stride)));
    }
    let vlm = r.vlm.unwrap_or_default();
    let concurrency = vlm.concurrency.unwrap_or(service.config().vlm.settings.concurrency);
    if concurrency == 0 || concurrency > limits.max_concurrency {
        return Err(bad(&format!("vlm.concurrency must be 1 to {}", limits.max_concurrency)));
    }
    let max_model = limits.max_model_name_bytes;
    if let Some(m) = &vlm.model
        && (m.is_empty()
            || m.len() > max_model
            || !m.bytes().all(|b| b.is_ascii_alphanumeric() || b"._:/-@".contains(&b)))
    {
        return Err(bad(&format!(
            "vlm.model must be 1 to {max_model} characters of letters, digits and ._:/-@"
        )));
    }
    let name = r.name.unwrap_or_default();
    let max_name = limits.max_session_name_chars;
    if name.chars().count() > max_name || name.chars().any(char::is_control) {
        return Err(bad(&format!("name must be at most {max_name} printable characters")));
    }
    if let Some(up) = r.world_up
        && (up.iter().any(|v| !v.is_finite()) || up.iter().all(|v| *v == 0.0))
    {
        return Err(bad("world_up must be three finite numbers, not all zero"));
    }
    if let Some(rate) = r.rate_hz
        && !(rate.is_finite() && rate > 0.0 && rate <= limits.max_rate_hz)
    {
        return Err(bad(&format!("rate_hz must be in (0, {}]", limits.max_rate_hz)));
    }
    let (source, world_up, stride) = match (r.intrinsics, r.dataset) {
        (Some(_), Some(_)) => {
            return Err(bad("give either intrinsics (frames you post) or dataset, not both"));
        }
        (None, None) => {
            return Err(bad("give intrinsics (for frames you post) or dataset (a folder under --datasets)"));
        }
        (Some(k), None) => {
            if r.start.is_some()
                || r.end.is_some()
                || r.max_frames.is_some()
                || r.rate_hz.is_some()
                || r.bag.is_some()
            {
                return Err(bad("start, end, max_frames, rate_hz and bag are for dataset sessions"));
            }
            let max = limits.image.max_dimension;
            if k.width == 0 || k.height == 0 || k.width > max || k.height > max {
                return Err(bad(&format!("intrinsics: width and height must be 1 to {max}")));
            }
            // As a dataset manifest describes its camera (zing3d-datasets' `ManifestCamera`).
            let intrinsics =
                PinholeIntrinsics::from_description(k.width, k.height, k.fx, k.fy, (k.cx, k.cy), k.hfov_deg)
                    .map_err(|e| bad(&format!("intrinsics: {e}")))?;
            let units = r.depth_units_per_metre.unwrap_or(DEFAULT_DEPTH_UNITS_PER_METRE);
            if !(units.is_finite() && units > 0.0) {
                return Err(bad("depth_units_per_metre must be a positive number"));
            }
            (
                Source::Frames { intrinsics, depth_units_per_metre: units },
                r.world_up.unwrap_or([0.0, 0.0, 1.0]),
                stride,
            )
        }
        (None, Some(rel)) => {
            if r.depth_units_per_metre.is_some() {
                return Err(bad("depth_units_per_metre is for posted frames; a dataset knows its own"));
            }
            let path = dataset_path(service.config().datasets_root.as_deref(), &rel, &limits)?;
            let read = zing3d_datasets::ReadOptions {
                stride,
                start: r.start.unwrap_or(0),
                end: r.end,
                max_frames: r.max_frames,
                confine_to: service.config().datasets_root.clone(),
                bag: r.bag.clone().unwrap_or_default(),
                ..zing3d_datasets::ReadOptions::default()
            };
            let dataset =
                zing3d_datasets::open(&path, &read).map_err(|e| bad(&format!("dataset {rel:?}: {e}")))?;
            let up = dataset.world_up().up();
            let source = Source::Dataset {
                path,
                stride,
                start: read.start,
                end: read.end,
                max_frames: read.max_frames,
                bag: read.bag.clone(),
            };
            // The dataset applies the stride when it is read.
            (source, r.world_up.unwrap_or([up.x, up.y, up.z]), 1)
        }
    };
    Ok(SessionSpec {
        name,
        source,
        chunk_size,
        stride,
        world_up,
        vlm_model: vlm.model,
        concurrency,
        keep_images: r.keep_images.unwrap_or(false),
        rate_hz: r.rate_hz,
        continues: crate::request::continued(service, r.continues.as_deref(), world_up)?,
        frames_per_call: match &r.frames_per_call {
            None => None,
            Some(v) => Some(crate::request::frames_per_call(v, chunk_size).map_err(|m| bad(&m))?),
        },
    })
}

/// A dataset path inside the root: relative, no `..`, and still inside after links are resolved.
fn dataset_path(root: Option<&Path>, rel: &str, limits: &ServiceLimits) -> ApiResult<PathBuf> {
    let root = root.ok_or_else(|| {
        ApiError::forbidden("this server maps no datasets from its disk (start it with --datasets DIR)")
    })?;
    let p = Path::new(rel);
    let plain = !rel.is_empty()
        && rel.len() <= limits.max_dataset_path_bytes
        && !rel.contains('\0')
        && p.components().all(|c| matches!(c, std::path::Component::Normal(_)));
    if !plain {
        return Err(ApiError::forbidden(
            "dataset must be a relative path inside the server's datasets folder, without `..`",
        ));
    }
    let root = root
        .canonicalize()
        .map_err(|_| ApiError::unavailable("the server's datasets folder is not readable"))?;
    let full = root
        .join(p)
        .canonicalize()
        .map_err(|_| ApiError::not_found(format!("no dataset {:?}", clip(rel, QUOTED_PATH_CHARS))))?;
    if !full.starts_with(&root) {
        return Err(ApiError::forbidden("dataset must stay inside the server's datasets folder"));
    }
    Ok(full)
}

fn parse_json<T: serde::de::DeserializeOwned>(body: &[u8]) -> ApiResult<T> {
    serde_json::from_slice(body).map_err(|e| {
        let status = if e.is_data() { StatusCode::UNPROCESSABLE_ENTITY } else { StatusCode::BAD_REQUEST };
        ApiError::new(status, format!("bad JSON body: {e}"))
    })
}

fn new_session_id() -> String {
    let r: u64 = rand::random();
    format!("s{r:016x}")
}

async fn create_session(
    State(service): State<Arc<Service>>,
    headers: HeaderMap,
    body: Bytes,
) -> ApiResult<Response> {
    require_json(&headers)?;
    let request: SessionRequest = parse_json(&body)?;
    let svc = Arc::clone(&service);
    let session = blocking(move || {
        let Some(store) = &svc.store else {
            return Err(ApiError::conflict(
                "this server serves a graph read-only (--graph); it maps no sessions",
            ));
        };
        if svc.sessions().len() >= svc.config().limits.max_sessions {
            return Err(ApiError::conflict(format!(
                "the store holds the most sessions allowed ({})",
                svc.config().limits.max_sessions
            )));
        }
        let spec = spec_from_request(&svc, request)?;
        let id = new_session_id();
        let created_at = crate::now_rfc3339();
        let spec_text = serde_json::to_string(&spec)
            .map_err(|e| ApiError::internal(format!("cannot encode the session's settings: {e}")))?;
        store.create_session(&zing3d_store::NewSession {
            id: id.clone(),
            created_at: created_at.clone(),
            spec: spec_text,
        })?;
        let session = svc
            .start_session(id, created_at, spec, SessionState::Streaming.name(), false, crate::Build::Now)
            .map_err(|e| ApiError::unprocessable(format!("the session cannot start: {e}")))?;
        svc.insert(Arc::clone(&session));
        Ok((session.summary(), session.id.clone()))
    })
    .await?;
    let (summary, id) = session;
    let mut r = (StatusCode::CREATED, Json(summary)).into_response();
    if let Ok(v) = HeaderValue::from_str(&format!("/api/v1/sessions/{id}")) {
        r.headers_mut().insert(header::LOCATION, v);
    }
    Ok(r)
}

fn require_json(headers: &HeaderMap) -> ApiResult<()> {
    let ok = headers
        .get(header::CONTENT_TYPE)
        .and_then(|v| v.to_str().ok())
        .is_some_and(|v| v.trim_start().to_ascii_lowercase().starts_with("application/json"));
    if ok {
        Ok(())
    } else {
        Err(ApiError::new(
            StatusCode::UNSUPPORTED_MEDIA_TYPE,
            "send JSON with `Content-Type: application/json`",
        ))
    }
}

/// Parts of a frame read from the multipart body.
async fn read_parts(mut multipart: Multipart, max_fields: usize) -> ApiResult<FrameParts> {
    let mut parts = FrameParts::default();
    let mut fields = 0usize;
    let err = |e: axum::extract::multipart::MultipartError| {
        ApiError::new(e.status(), format!("multipart body: {}", e.body_text()))
    };
    while let Some(field) = multipart.next_field().await.map_err(err)? {
        fields += 1;
        if fields > max_fields {
            return Err(ApiError::bad_request("too many multipart fields"));
        }
        let name = field.name().unwrap_or_default().to_owned();
        let content_type = field.content_type().map(str::to_owned);
        let file_name = field.file_name().map(str::to_owned);
        let bytes = field.bytes().await.map_err(err)?.to_vec();
        let text = |b: Vec<u8>| {
            String::from_utf8(b)
                .map_err(|_| ApiError::bad_request(format!("field `{name}` is not UTF-8 text")))
        };
        let slot_taken = || ApiError::bad_request(format!("field `{name}` given twice"));
        match name.as_str() {
            "color" if parts.color.is_none() => parts.color = Some(bytes),
            "depth" if parts.depth.is_none() => parts.depth = Some((bytes, content_type, file_name)),
            "pose" if parts.pose.is_none() => parts.pose = Some(text(bytes)?),
            "timestamp" if parts.timestamp.is_none() => parts.timestamp = Some(text(bytes)?),
            "name" if parts.name.is_none() => parts.name = Some(text(bytes)?),
            "seq" if parts.seq.is_none() => parts.seq = Some(text(bytes)?),
            "color" | "depth" | "pose" | "timestamp" | "name" | "seq" => return Err(slot_taken()),
            other => {
                return Err(ApiError::bad_request(format!(
                    "unknown field `{}`; a frame has color, depth, pose, timestamp, name, seq",
                    clip(other, QUOTED_NAME_CHARS)
                )));
            }
        }
    }
    Ok(parts)
}

async fn post_frame(
    State(service): State<Arc<Service>>,
    UrlPath(id): UrlPath<String>,
    multipart: Multipart,
) -> ApiResult<Response> {
    let session = session_of(&service, &id)?;
    let Source::Frames { intrinsics, depth_units_per_metre } = session.spec.source.clone() else {
        return Err(ApiError::conflict("this session takes no posted frames"));
    };
    let limits = service.config().limits;
    let parts = match read_parts(multipart, limits.max_frame_fields).await {
        Ok(p) => p,
        Err(e) => {
            service.metrics().frames_rejected.fetch_add(1, Ordering::Relaxed);
            return Err(e);
        }
    };
    let svc = Arc::clone(&service);
    let reply = blocking(move || {
        let frame = crate::frames::validate(parts, &intrinsics, depth_units_per_metre, &limits);
        let frame = match frame {
            Ok(f) => f,
            Err(e) => {
                svc.metrics().frames_rejected.fetch_add(1, Ordering::Relaxed);
                return Err(e);
            }
        };
        session.ingest(frame)
    })
    .await?;
    Ok(Json(reply).into_response())
}

async fn finish(State(service): State<Arc<Service>>, UrlPath(id): UrlPath<String>) -> ApiResult<Response> {
    let session = session_of(&service, &id)?;
    let summary = blocking(move || session.finish()).await?;
    Ok((StatusCode::ACCEPTED, Json(summary)).into_response())
}

async fn retry(State(service): State<Arc<Service>>, UrlPath(id): UrlPath<String>) -> ApiResult<Response> {
    let session = session_of(&service, &id)?;
    let summary = blocking(move || {
        let retried = session.retry_failed()?;
        Ok(RetryBody { retrying: retried, session: session.summary() })
    })
    .await?;
    Ok((StatusCode::ACCEPTED, Json(summary)).into_response())
}

fn flag(q: &HashMap<String, String>, key: &str) -> ApiResult<bool> {
    match q.get(key).map(String::as_str) {
        None | Some("false" | "0") => Ok(false),
        Some("true" | "1" | "") => Ok(true),
        Some(v) => Err(ApiError::bad_request(format!(
            "{key}={:?}: expected true or false",
            clip(v, QUOTED_VALUE_CHARS)
        ))),
    }
}

/// Whether an `If-None-Match` header names `etag` (or `*`): a list of entity tags, weak ones compared
/// weakly (RFC 9110, 13.1.2).
fn none_match(headers: &HeaderMap, etag: &str) -> bool {
    headers
        .get_all(header::IF_NONE_MATCH)
        .iter()
        .filter_map(|v| v.to_str().ok())
        .any(|v| v.split(',').map(str::trim).any(|t| t == "*" || t.strip_prefix("W/").unwrap_or(t) == etag))
}

async fn get_graph(
    State(service): State<Arc<Service>>,
    UrlPath(id): UrlPath<String>,
    Query(q): Query<HashMap<String, String>>,
    headers: HeaderMap,
) -> ApiResult<Response> {
    let session = session_of(&service, &id)?;
    let clouds = flag(&q, "clouds")?;
    let p = session.published();
    // One tag per version and representation (with clouds or without).
    let etag = if clouds { format!("\"{}-clouds\"", p.version) } else { format!("\"{}\"", p.version) };
    if none_match(&headers, &etag) {
        let mut r = StatusCode::NOT_MODIFIED.into_response();
        if let Ok(v) = HeaderValue::from_str(&etag) {
            r.headers_mut().insert(header::ETAG, v);
        }
        return Ok(r);
    }
    let mut r = if clouds {
        let g = Arc::clone(&p.graph);
        let graph = blocking(move || {
            raw(g
                .to_json_string(&zing3d_graph::SaveOptions { include_clouds: true, pretty: false })
                .map_err(|e| ApiError::internal(e.to_string()))?)
        })
        .await?;
        Json(GraphBody { version: p.version, graph: &graph }).into_response()
    } else {
        Json(GraphBody { version: p.version, graph: &p.graph_json }).into_response()
    };
    if let Ok(v) = HeaderValue::from_str(&etag) {
        r.headers_mut().insert(header::ETAG, v);
    }
    Ok(r)
}

pub(crate) fn since_of(q: &HashMap<String, String>, headers: Option<&HeaderMap>) -> ApiResult<Option<u64>> {
    let text = q.get("since").cloned().or_else(|| {
        headers.and_then(|h| h.get("last-event-id")).and_then(|v| v.to_str().ok()).map(str::to_owned)
    });
    match text {
        None => Ok(None),
        Some(t) => t.trim().parse::<u64>().map(Some).map_err(|_| {
            ApiError::bad_request(format!("since={:?} is not a version number", clip(&t, QUOTED_VALUE_CHARS)))
        }),
    }
}

async fn get_changes(
    State(service): State<Arc<Service>>,
    UrlPath(id): UrlPath<String>,
    Query(q): Query<HashMap<String, String>>,
) -> ApiResult<Response> {
    let session = session_of(&service, &id)?;
    let since = since_of(&q, None)?
        .ok_or_else(|| ApiError::bad_request("give since=V, the version you have (0: none)"))?;
    let body = blocking(move || session.changes_since(since)).await?;
    Ok(Json(body).into_response())
}

async fn view_model(
    State(service): State<Arc<Service>>,
    UrlPath(id): UrlPath<String>,
) -> ApiResult<Response> {
    let session = session_of(&service, &id)?;
    let p = session.published();
    let g = Arc::clone(&p.graph);
    let model = blocking(move || {
        raw(zing3d_viewer::view_model_json(&g, &zing3d_viewer::ViewerOptions::default())
            .map_err(|e| ApiError::internal(e.to_string()))?)
    })
    .await?;
    Ok(Json(ViewModelBody { version: p.version, model: &model }).into_response())
}

/// `POST .../query`.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct QueryRequest {
    /// The query, e.g. "go near the sofa".
    pub query: String,
    /// The robot's position `[x, y, z]` in the world frame.
    pub pose: Option<[f64; 3]>,
    /// At most this many objects besides the goal (default `QueryOptions::default().max_kept`).
    pub max: Option<usize>,
    /// The robot's radius, metres (default `QueryOptions::default().robot_radius_m`).
    pub robot_radius_m: Option<f64>,
    /// Let the server's VLM (Gemini or OpenAI-compatible) choose the goal and its relevant objects, as
    /// `zing3d query --vlm` does; default: the offline ranker. When the call or its answer fails, the
    /// ranker answers and says so in `warnings`.
    pub vlm: Option<bool>,
}

/// The session's map of its lowest storey, if a floor was seen.
fn session_map(service: &Service, session: &Session) -> Option<OccupancyMap> {
    session_maps(service, session).into_iter().next()
}

/// The session's maps, one per storey, lowest first (none before a floor was seen).
fn session_maps(service: &Service, session: &Session) -> Vec<OccupancyMap> {
    if session.state() == SessionState::ReadOnly {
        return service.read_only_maps.clone();
    }
    session.with_mapper(|m| zing3d_pipeline::maps_of(m).ok()).flatten().unwrap_or_default()
}

async fn query(
    State(service): State<Arc<Service>>,
    UrlPath(id): UrlPath<String>,
    headers: HeaderMap,
    body: Bytes,
) -> ApiResult<Response> {
    let session = session_of(&service, &id)?;
    require_json(&headers)?;
    let q: QueryRequest = parse_json(&body)?;
    let bad = |m: &str| ApiError::unprocessable(m);
    let limits = service.config().limits;
    if q.query.trim().is_empty() || q.query.chars().count() > limits.max_query_chars {
        return Err(bad(&format!("query must be 1 to {} characters", limits.max_query_chars)));
    }
    let far = zing3d_geometry::MAX_TRANSLATION_M;
    if q.pose.is_some_and(|p| p.iter().any(|v| !(v.is_finite() && v.abs() <= far))) {
        return Err(bad(&format!(
            "pose must be three finite numbers [x, y, z] within {far} m of the origin"
        )));
    }
    let defaults = QueryOptions::default();
    let max = q.max.unwrap_or(defaults.max_kept);
    if max == 0 || max > limits.max_query_objects {
        return Err(bad(&format!("max must be 1 to {}", limits.max_query_objects)));
    }
    let radius = q.robot_radius_m.unwrap_or(defaults.robot_radius_m);
    if !(radius.is_finite() && (0.0..=limits.max_robot_radius_m).contains(&radius)) {
        return Err(bad(&format!("robot_radius_m must be 0 to {}", limits.max_robot_radius_m)));
    }
    let backend = if q.vlm.unwrap_or(false) {
        let vlm = &service.config().vlm;
        if !matches!(vlm.backend, zing3d_vlm::BackendKind::Gemini | zing3d_vlm::BackendKind::OpenAi) {
            return Err(bad(&format!(
                "this server's VLM ({}) cannot choose goals; leave out `vlm` for the offline ranker",
                vlm.backend.name()
            )));
        }
        let request = crate::BackendRequest { dataset: None, model: session.spec.vlm_model.as_deref() };
        Some(
            crate::default_backend(vlm, &request)
                .map_err(|e| ApiError::unavailable(format!("the VLM: {e}")))?,
        )
    } else {
        None
    };
    let svc = Arc::clone(&service);
    let asks_vlm = backend.is_some();
    let run = move || -> ApiResult<zing3d_query::QueryResult> {
        let maps = session_maps(&svc, &session);
        let graph = session.published().graph.clone();
        let pose = q.pose.map(|p| Point3::new(p[0], p[1], p[2]));
        let options = QueryOptions { max_kept: max, robot_radius_m: radius, ..defaults };
        let r = match &backend {
            None => zing3d_query::answer(&graph, &maps[..], &q.query, pose.as_ref(), &options),
            Some(b) => zing3d_query::answer_with_vlm(
                &graph,
                &maps[..],
                &q.query,
                pose.as_ref(),
                &options,
                b.as_ref(),
            ),
        }
        .map_err(|e| ApiError::unprocessable(e.to_string()))?;
        Ok(r)
    };
    let result = if asks_vlm {
        // The VLM call runs its own runtime: on a plain thread, not one of the server's, and a bounded
        // number of them.
        let Ok(permit) = Arc::clone(&service.vlm_queries).try_acquire_owned() else {
            service.metrics().overloaded.fetch_add(1, Ordering::Relaxed);
            return Err(ApiError::unavailable(format!(
                "{} queries with a VLM are in flight, the most this server runs; try again shortly",
                limits.max_vlm_queries
            )));
        };
        let (tx, rx) = tokio::sync::oneshot::channel();
        let spawned = std::thread::Builder::new().name("zing3d-query".into()).spawn(move || {
            let _permit = permit;
            let _ = tx.send(run());
        });
        spawned.map_err(|e| ApiError::unavailable(format!("cannot start the query: {e}")))?;
        rx.await.map_err(|_| ApiError::internal("the query failed; see the server's log"))??
    } else {
        blocking(run).await?
    };
    Ok(Json(result).into_response())
}

async fn export(
    State(service): State<Arc<Service>>,
    UrlPath((id, format)): UrlPath<(String, String)>,
    Query(q): Query<HashMap<String, String>>,
) -> ApiResult<Response> {
    let session = session_of(&service, &id)?;
    let graph = session.published().graph.clone();
    if format == "mcap" {
        // The graph as ROS 2 markers, as `zing3d export --to mcap` writes them: a snapshot to open in
        // Foxglove beside the bag (not a live stream).
        // Default: the world frame of the session's bag, else `map`.
        let frame_id =
            q.get("frame_id").cloned().or_else(|| session.world_frame()).unwrap_or_else(|| "map".into());
        if frame_id.is_empty() || frame_id.len() > 256 {
            return Err(ApiError::unprocessable("frame_id must be 1 to 256 characters"));
        }
        let bytes = blocking(move || {
            let json = graph
                .to_json_string(&zing3d_graph::SaveOptions { include_clouds: false, pretty: false })
                .map_err(|e| ApiError::internal(format!("export failed: {e}")))?;
            let options =
                zing3d_viewer::MarkerOptions { frame_id, ..zing3d_viewer::MarkerOptions::default() };
            zing3d_viewer::ros_markers(&json, &options)
                .map_err(|e| ApiError::internal(format!("export failed: {e}")))
        })
        .await?;
        let mut r = (StatusCode::OK, bytes).into_response();
        r.headers_mut().insert(header::CONTENT_TYPE, HeaderValue::from_static("application/octet-stream"));
        return Ok(r);
    }
    let Some(format) = ExportFormat::from_name(&format) else {
        let names: Vec<&str> = ExportFormat::ALL.iter().map(|f| f.name()).collect();
        return Err(ApiError::not_found(format!(
            "no export format {:?}; expected one of {}, mcap",
            clip(&format, QUOTED_VALUE_CHARS),
            names.join(", ")
        )));
    };
    let (content_type, bytes) = blocking(move || {
        let mut out = Vec::new();
        graph
            .export(format, &mut out, &ExportOptions::default(), &PlyOptions::default())
            .map_err(|e| ApiError::internal(format!("export failed: {e}")))?;
        Ok((format.content_type(), out))
    })
    .await?;
    let mut r = (StatusCode::OK, bytes).into_response();
    r.headers_mut().insert(header::CONTENT_TYPE, HeaderValue::from_static(content_type));
    Ok(r)
}

async fn map(State(service): State<Arc<Service>>, UrlPath(id): UrlPath<String>) -> ApiResult<Response> {
    let session = session_of(&service, &id)?;
    let version = session.published().version;
    let svc = Arc::clone(&service);
    let body = blocking(move || {
        let map = session_map(&svc, &session)
            .ok_or_else(|| ApiError::not_found("no traversability map yet: no floor seen"))?;
        let mut pgm = Vec::new();
        map.write_pgm(&mut pgm).map_err(|e| ApiError::internal(e.to_string()))?;
        Ok(MapBody {
            version,
            resolution_m: map.resolution_m,
            yaml: map.yaml("map.pgm"),
            pgm_base64: base64::engine::general_purpose::STANDARD.encode(pgm),
        })
    })
    .await?;
    Ok(Json(body).into_response())
}

/// The maps a graph file's storeys name (or the one its building names, or `map.yaml` beside it), if
/// they read (a graph without a map is served without one; a map that is there but does not read, or
/// whose files lie outside the graph's folder, is logged and not served).
pub(crate) fn load_maps_beside(graph_path: &Path, graph: &SceneGraph) -> Vec<OccupancyMap> {
    zing3d_pipeline::read_maps_beside(graph_path, graph)
        .map_err(|e| tracing::warn!("serving without a map: {e}"))
        .unwrap_or_default()
}
