//! The middleware every request passes: status metrics and JSON errors (outermost), CORS, the
//! per-client rate limit, and bearer-token auth.

use std::collections::HashMap;
use std::net::{IpAddr, SocketAddr};
use std::sync::{Arc, Mutex};
use std::time::Instant;

use axum::body::Body;
use axum::extract::{ConnectInfo, Request, State};
use axum::http::{HeaderValue, Method, StatusCode, header};
use axum::middleware::Next;
use axum::response::{IntoResponse, Response};

use crate::Service;
use crate::error::ApiError;

/// A token bucket per client address.
#[derive(Debug)]
pub(crate) struct RateLimiter {
    rate_per_s: f64,
    burst: f64,
    buckets: Mutex<HashMap<IpAddr, (f64, Instant)>>,
}

/// Clients remembered before idle ones are forgotten.
const MAX_TRACKED_CLIENTS: usize = 10_000;

impl RateLimiter {
    pub(crate) fn new(rate_per_s: f64, burst: f64) -> Self {
        Self { rate_per_s, burst, buckets: Mutex::new(HashMap::new()) }
    }

    /// Takes one token for `ip`; `Err(seconds until one is free)` when there is none.
    pub(crate) fn take(&self, ip: IpAddr) -> Result<(), f64> {
        let now = Instant::now();
        let mut map = self.buckets.lock().unwrap_or_else(std::sync::PoisonError::into_inner);
        if map.len() >= MAX_TRACKED_CLIENTS && !map.contains_key(&ip) {
            let full = self.burst;
            let rate = self.rate_per_s;
            map.retain(|_, (tokens, t)| *tokens + now.duration_since(*t).as_secs_f64() * rate < full);
        }
        let (tokens, last) = map.entry(ip).or_insert((self.burst, now));
        *tokens = (*tokens + now.duration_since(*last).as_secs_f64() * self.rate_per_s).min(self.burst);
        *last = now;
        if *tokens >= 1.0 {
            *tokens -= 1.0;
            Ok(())
        } else {
            Err((1.0 - *tokens) / self.rate_per_s)
        }
    }
}

/// Compares in time independent of where the strings differ.
fn same_secret(a: &[u8], b: &[u8]) -> bool {
    if a.len() != b.len() {
        return false;
    }
    a.iter().zip(b).fold(0u8, |acc, (x, y)| acc | (x ^ y)) == 0
}

/// The token of a request: `Authorization: Bearer T`, or `access_token=T` in the query (for
/// `EventSource`, which cannot send headers).
fn request_token(req: &Request) -> Option<String> {
    if let Some(v) = req.headers().get(header::AUTHORIZATION).and_then(|v| v.to_str().ok()) {
        return v.strip_prefix("Bearer ").map(|t| t.trim().to_owned());
    }
    req.uri()
        .query()
        .and_then(|q| q.split('&').find_map(|kv| kv.strip_prefix("access_token=").map(percent_decode)))
}

/// Decodes `%XX` escapes and `+` (a query value).
pub(crate) fn percent_decode(s: &str) -> String {
    let bytes = s.as_bytes();
    let mut out = Vec::with_capacity(bytes.len());
    let mut i = 0;
    while i < bytes.len() {
        match bytes[i] {
            b'%' if i + 2 < bytes.len() => {
                let hex = std::str::from_utf8(&bytes[i + 1..i + 3])
                    .ok()
                    .and_then(|h| u8::from_str_radix(h, 16).ok());
                match hex {
                    Some(b) => {
                        out.push(b);
                        i += 3;
                    }
                    None => {
                        out.push(b'%');
                        i += 1;
                    }
                }
            }
            b'+' => {
                out.push(b' ');
                i += 1;
            }
            b => {
                out.push(b);
                i += 1;
            }
        }
    }
    String::from_utf8_lossy(&out).into_owned()
}

/// Auth: the API and the metrics need the token when the server has one; `/`, `/healthz` and the
/// page's assets do not.
pub(crate) async fn auth(State(service): State<Arc<Service>>, req: Request, next: Next) -> Response {
    let path = req.uri().path();
    let protected = path.starts_with("/api/") || path == "/metrics";
    if let (true, Some(expected)) = (protected, service.config().token.as_deref()) {
        let ok = request_token(&req).is_some_and(|t| same_secret(t.as_bytes(), expected.as_bytes()));
        if !ok {
            let mut r = ApiError {
                status: StatusCode::UNAUTHORIZED,
                message: "missing or wrong token: send `Authorization: Bearer <token>`".into(),
            }
            .into_response();
            r.headers_mut().insert(header::WWW_AUTHENTICATE, HeaderValue::from_static("Bearer"));
            return r;
        }
    }
    next.run(req).await
}

/// The per-client rate limit (`/healthz` is exempt, so probes never fail because of load).
pub(crate) async fn rate_limit(
    State(service): State<Arc<Service>>,
    ConnectInfo(peer): ConnectInfo<SocketAddr>,
    req: Request,
    next: Next,
) -> Response {
    if req.uri().path() != "/healthz"
        && let Err(wait_s) = service.limiter.take(peer.ip())
    {
        service.metrics().rate_limited.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
        let mut r = ApiError {
            status: StatusCode::TOO_MANY_REQUESTS,
            message: format!(
                "rate limit of {} requests/s exceeded; retry later",
                service.config().limits.rate_per_s
            ),
        }
        .into_response();
        let secs = wait_s.ceil().max(1.0) as u64;
        if let Ok(v) = HeaderValue::from_str(&secs.to_string()) {
            r.headers_mut().insert(header::RETRY_AFTER, v);
        }
        return r;
    }
    next.run(req).await
}

/// Refuses a body whose `Content-Length` is over the route's limit before reading any of it (the body
/// limit layers catch bodies without a length while they are read).
pub(crate) async fn early_limit(State(service): State<Arc<Service>>, req: Request, next: Next) -> Response {
    let limits = service.config().limits;
    let limit =
        if req.uri().path().ends_with("/frames") { limits.max_frame_bytes } else { limits.max_json_bytes };
    let length = req
        .headers()
        .get(header::CONTENT_LENGTH)
        .and_then(|v| v.to_str().ok())
        .and_then(|v| v.trim().parse::<u64>().ok());
    if length.is_some_and(|n| n > limit as u64) {
        let mut r =
            ApiError::too_large(format!("the body is over the limit of {limit} bytes")).into_response();
        r.headers_mut().insert(header::CONNECTION, HeaderValue::from_static("close"));
        return r;
    }
    next.run(req).await
}

/// CORS for the one allowed origin; without one, no CORS headers (browsers then refuse cross-origin
/// reads) and preflights are refused.
pub(crate) async fn cors(State(service): State<Arc<Service>>, req: Request, next: Next) -> Response {
    let origin = req.headers().get(header::ORIGIN).cloned();
    let allowed = service.config().cors_origin.as_deref();
    let matches = match (&origin, allowed) {
        (Some(o), Some(a)) => o.as_bytes() == a.as_bytes(),
        _ => false,
    };
    if req.method() == Method::OPTIONS {
        if !matches {
            return ApiError {
                status: StatusCode::FORBIDDEN,
                message: "cross-origin requests are not allowed".into(),
            }
            .into_response();
        }
        let mut r = StatusCode::NO_CONTENT.into_response();
        let h = r.headers_mut();
        if let Some(o) = origin {
            h.insert(header::ACCESS_CONTROL_ALLOW_ORIGIN, o);
        }
        h.insert(header::ACCESS_CONTROL_ALLOW_METHODS, HeaderValue::from_static("GET, POST, OPTIONS"));
        h.insert(
            header::ACCESS_CONTROL_ALLOW_HEADERS,
            HeaderValue::from_static("authorization, content-type"),
        );
        h.insert(header::ACCESS_CONTROL_MAX_AGE, HeaderValue::from_static("600"));
        return r;
    }
    let mut r = next.run(req).await;
    if matches && let Some(o) = origin {
        r.headers_mut().insert(header::ACCESS_CONTROL_ALLOW_ORIGIN, o);
        r.headers_mut().insert(header::VARY, HeaderValue::from_static("Origin"));
    }
    r
}

/// Counts statuses and turns every error that is not JSON yet (axum's rejections, unknown routes,
/// wrong methods, body limits) into the service's JSON error.
pub(crate) async fn json_errors(State(service): State<Arc<Service>>, req: Request, next: Next) -> Response {
    let r = next.run(req).await;
    let status = r.status();
    service.metrics().record_status(status.as_u16());
    if !(status.is_client_error() || status.is_server_error()) {
        return r;
    }
    let is_json = r
        .headers()
        .get(header::CONTENT_TYPE)
        .and_then(|v| v.to_str().ok())
        .is_some_and(|v| v.starts_with("application/json"));
    if is_json {
        return r;
    }
    let (parts, body) = r.into_parts();
    let text = axum::body::to_bytes(body, 4096)
        .await
        .map(|b| String::from_utf8_lossy(&b).into_owned())
        .unwrap_or_default();
    let message = match status {
        StatusCode::NOT_FOUND if text.is_empty() => {
            "no such route; the API is under /api/v1 (see docs/serve.md)".into()
        }
        StatusCode::METHOD_NOT_ALLOWED if text.is_empty() => "method not allowed on this route".into(),
        StatusCode::PAYLOAD_TOO_LARGE => format!("the request body is over the limit: {text}"),
        _ if text.is_empty() => status.canonical_reason().unwrap_or("error").to_owned(),
        _ => text,
    };
    let mut out = Response::new(Body::from(ApiError::body(status, &message).to_string()));
    *out.status_mut() = status;
    let mut headers = parts.headers;
    headers.insert(header::CONTENT_TYPE, HeaderValue::from_static("application/json"));
    headers.remove(header::CONTENT_LENGTH);
    *out.headers_mut() = headers;
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_bucket_refills_at_its_rate_and_caps_at_its_burst() {
        let l = RateLimiter::new(10.0, 3.0);
        let ip: IpAddr = [127, 0, 0, 1].into();
        assert!(l.take(ip).is_ok() && l.take(ip).is_ok() && l.take(ip).is_ok());
        let wait = l.take(ip).unwrap_err();
        assert!(wait > 0.0 && wait <= 0.1 + 1e-9, "{wait}");
        let other: IpAddr = [10, 0, 0, 2].into();
        assert!(l.take(other).is_ok(), "clients have their own buckets");
    }

    #[test]
    fn secrets_compare_whole() {
        assert!(same_secret(b"abcdef", b"abcdef"));
        assert!(!same_secret(b"abcdef", b"abcdeg"));
        assert!(!same_secret(b"abc", b"abcdef"));
    }

    #[test]
    fn query_values_are_percent_decoded() {
        assert_eq!(percent_decode("a%20b+c%2F"), "a b c/");
        assert_eq!(percent_decode("%zz%"), "%zz%");
    }
}
