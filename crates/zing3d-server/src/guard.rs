//! The middleware every request passes: status metrics and JSON errors (outermost), CORS, the
//! per-client rate limit, and bearer-token auth.

use std::net::{IpAddr, SocketAddr};
use std::num::NonZeroU32;
use std::sync::Arc;
use std::sync::atomic::Ordering;
use std::time::Duration;

use axum::body::Body;
use axum::extract::{ConnectInfo, Request, State};
use axum::http::{HeaderValue, Method, StatusCode, header};
use axum::middleware::Next;
use axum::response::{IntoResponse, Response};
use governor::clock::Clock;
use governor::{DefaultKeyedRateLimiter, Quota};
use subtle::ConstantTimeEq;

use crate::error::ApiError;
use crate::{Service, ServiceLimits};

/// A token bucket per client address (`governor`'s GCRA, which is one), forgetting idle clients once it
/// tracks too many.
#[derive(Debug)]
pub(crate) struct RateLimiter {
    limiter: DefaultKeyedRateLimiter<IpAddr>,
    max_clients: usize,
}

impl RateLimiter {
    /// A limiter of `limits.rate_per_s` sustained and `limits.rate_burst` at once per client (both
    /// checked by [`crate::ServerConfig::validate`]: positive, a burst of at least 1).
    pub(crate) fn new(limits: &ServiceLimits) -> Self {
        // One token every 1/rate seconds, within the nanoseconds governor counts in.
        let longest = Duration::from_nanos(u64::MAX);
        let period = Duration::try_from_secs_f64(1.0 / limits.rate_per_s)
            .unwrap_or(longest)
            .clamp(Duration::from_nanos(1), longest);
        let burst = NonZeroU32::new(limits.rate_burst.clamp(1.0, f64::from(u32::MAX)) as u32)
            .unwrap_or(NonZeroU32::MIN);
        let quota =
            Quota::with_period(period).unwrap_or(Quota::per_second(NonZeroU32::MAX)).allow_burst(burst);
        Self { limiter: DefaultKeyedRateLimiter::keyed(quota), max_clients: limits.max_tracked_clients }
    }

    /// Takes one token for `ip`; `Err(seconds until one is free)` when there is none.
    pub(crate) fn take(&self, ip: IpAddr) -> Result<(), f64> {
        if self.limiter.len() >= self.max_clients {
            // Clients whose bucket is full again are the same as new ones: forget them.
            self.limiter.retain_recent();
        }
        self.limiter
            .check_key(&ip)
            .map_err(|not_until| not_until.wait_time_from(self.limiter.clock().now()).as_secs_f64())
    }
}

/// Compares in time independent of where the strings differ (`subtle`; only the length shows).
fn same_secret(a: &[u8], b: &[u8]) -> bool {
    a.ct_eq(b).into()
}

/// The token of a request: `Authorization: Bearer T`, or `access_token=T` in the query (for
/// `EventSource`, which cannot send headers), decoded as a form value (`%XX`, `+`).
fn request_token(req: &Request) -> Option<String> {
    if let Some(v) = req.headers().get(header::AUTHORIZATION).and_then(|v| v.to_str().ok()) {
        return v.strip_prefix("Bearer ").map(|t| t.trim().to_owned());
    }
    let query = req.uri().query()?;
    form_urlencoded::parse(query.as_bytes()).find(|(k, _)| k == "access_token").map(|(_, v)| v.into_owned())
}

/// Auth: the API and the metrics need the token when the server has one; `/`, `/healthz` and the
/// page's assets do not.
pub(crate) async fn auth(State(service): State<Arc<Service>>, req: Request, next: Next) -> Response {
    let path = req.uri().path();
    let protected = path.starts_with("/api/") || path == "/metrics";
    if let (true, Some(expected)) = (protected, service.config().token.as_deref()) {
        let ok = request_token(&req).is_some_and(|t| same_secret(t.as_bytes(), expected.as_bytes()));
        if !ok {
            let mut r = ApiError::new(
                StatusCode::UNAUTHORIZED,
                "missing or wrong token: send `Authorization: Bearer <token>`",
            )
            .into_response();
            r.headers_mut().insert(header::WWW_AUTHENTICATE, HeaderValue::from_static("Bearer"));
            return r;
        }
    }
    next.run(req).await
}

/// The host part of a `Host` header value (`name:port`, `[v6]:port`, `name`), lower case.
fn host_name(host: &str) -> String {
    let host = host.trim();
    let name =
        if let Some(rest) = host.strip_prefix('[') {
            rest.split(']').next().unwrap_or_default()
        } else {
            host.rsplit_once(':').map_or(host, |(name, port)| {
                if port.chars().all(|c| c.is_ascii_digit()) { name } else { host }
            })
        };
    name.to_ascii_lowercase()
}

/// Whether a server with no token answers to `Host: host`: loopback names and addresses, the bound
/// address, and the configured [`crate::ServerConfig::allowed_hosts`]. Anything else is a page of
/// another site reaching this server through a name it resolved to loopback (DNS rebinding).
fn host_allowed(host: &str, config: &crate::ServerConfig) -> bool {
    let name = host_name(host);
    let loopback = name == "localhost"
        || name.ends_with(".localhost")
        || name.parse::<IpAddr>().is_ok_and(|ip| ip.is_loopback());
    loopback
        || name.parse::<IpAddr>().is_ok_and(|ip| ip == config.bind)
        || config.allowed_hosts.iter().any(|h| h.eq_ignore_ascii_case(&name))
}

/// Refuses what another site's page could do with this server: without a token, requests whose `Host`
/// is not this server's (403); and writes (any method but GET, HEAD, OPTIONS) whose `Origin` is
/// neither this server's own (`http://` + the request's `Host`) nor the allowed CORS origin (403), a
/// `text/plain` form post from a foreign page among them.
pub(crate) async fn same_site(State(service): State<Arc<Service>>, req: Request, next: Next) -> Response {
    let config = service.config();
    let host = req.headers().get(header::HOST).and_then(|v| v.to_str().ok()).map(str::to_owned);
    if config.token.is_none()
        && let Some(h) = &host
        && !host_allowed(h, config)
    {
        return ApiError::forbidden(format!(
            "this server does not answer to the host name {:?} (without a token it answers to loopback names and its address; see --allow-host)",
            host_name(h)
        ))
        .into_response();
    }
    let write = !matches!(*req.method(), Method::GET | Method::HEAD | Method::OPTIONS);
    if write && let Some(origin) = req.headers().get(header::ORIGIN) {
        let origin = origin.to_str().unwrap_or("null");
        let own = host.as_deref().is_some_and(|h| {
            origin.eq_ignore_ascii_case(&format!("http://{h}"))
                || origin.eq_ignore_ascii_case(&format!("https://{h}"))
        });
        let allowed = config.cors_origin.as_deref().is_some_and(|a| a == origin);
        if !(own || allowed) {
            return ApiError::forbidden(format!(
                "a write from the page of another origin ({origin}) is refused (see --cors-origin)"
            ))
            .into_response();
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
        let mut r = ApiError::new(
            StatusCode::TOO_MANY_REQUESTS,
            format!("rate limit of {} requests/s exceeded; retry later", service.config().limits.rate_per_s),
        )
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
    let limit = body_limit(&service.config().limits, &req);
    if content_length(&req).is_some_and(|n| n > limit) {
        return too_large(limit);
    }
    next.run(req).await
}

/// The route's body limit: a frame's, or a JSON body's.
fn body_limit(limits: &ServiceLimits, req: &Request) -> usize {
    if req.uri().path().ends_with("/frames") { limits.max_frame_bytes } else { limits.max_json_bytes }
}

/// The request's `Content-Length`, when it gives one that reads.
fn content_length(req: &Request) -> Option<usize> {
    let v = req.headers().get(header::CONTENT_LENGTH)?.to_str().ok()?;
    // A length beyond the address space is over every limit.
    v.trim().parse::<u64>().ok().map(|n| usize::try_from(n).unwrap_or(usize::MAX))
}

/// 413 for a body over `limit`, closing the connection (its rest is not read).
fn too_large(limit: usize) -> Response {
    let mut r = ApiError::too_large(format!("the body is over the limit of {limit} bytes")).into_response();
    r.headers_mut().insert(header::CONNECTION, HeaderValue::from_static("close"));
    r
}

/// Bytes per permit of the body budget (a semaphore counts at most `u32::MAX` permits).
const BUDGET_UNIT_BYTES: usize = 1024;

/// The semaphore of request-body bytes held at once.
pub(crate) fn body_budget(limits: &ServiceLimits) -> Arc<tokio::sync::Semaphore> {
    Arc::new(tokio::sync::Semaphore::new(limits.max_body_bytes_in_flight.div_ceil(BUDGET_UNIT_BYTES)))
}

/// Reads a request's whole body before the handler runs: within `body_read_timeout_s` (a client
/// that trickles its body gets 408 and the connection closes), holding its size (its
/// `Content-Length`, or the route's limit when it gives none) of the bytes-in-flight budget until the
/// answer is made (503 with `Retry-After` when the budget is spent).
pub(crate) async fn read_body(State(service): State<Arc<Service>>, req: Request, next: Next) -> Response {
    if matches!(*req.method(), Method::GET | Method::HEAD | Method::OPTIONS | Method::DELETE) {
        return next.run(req).await;
    }
    let limits = service.config().limits;
    let limit = body_limit(&limits, &req);
    let length = content_length(&req).unwrap_or(limit).min(limit);
    let units = u32::try_from(length.div_ceil(BUDGET_UNIT_BYTES).max(1)).unwrap_or(u32::MAX);
    let deadline = std::time::Duration::from_secs_f64(limits.body_read_timeout_s);
    let Ok(_held) = Arc::clone(&service.body_budget).try_acquire_many_owned(units) else {
        service.metrics().overloaded.fetch_add(1, Ordering::Relaxed);
        // The body is read and dropped as it comes (nothing held), within the deadline, so that the
        // client reads the answer rather than a connection reset in the middle of its upload.
        let _ = tokio::time::timeout(deadline, drain(req.into_body(), limit)).await;
        let mut r = ApiError::unavailable("too many uploads in flight; try again shortly").into_response();
        r.headers_mut().insert(header::RETRY_AFTER, HeaderValue::from_static("1"));
        return r;
    };
    let (parts, body) = req.into_parts();
    let bytes = match tokio::time::timeout(deadline, axum::body::to_bytes(body, limit)).await {
        Ok(Ok(b)) => b,
        Ok(Err(_)) => return too_large(limit),
        Err(_) => {
            service.metrics().overloaded.fetch_add(1, Ordering::Relaxed);
            let mut r = ApiError::new(
                StatusCode::REQUEST_TIMEOUT,
                format!("the body did not arrive within {} s", limits.body_read_timeout_s),
            )
            .into_response();
            r.headers_mut().insert(header::CONNECTION, HeaderValue::from_static("close"));
            return r;
        }
    };
    next.run(Request::from_parts(parts, axum::body::Body::from(bytes))).await
}

/// Reads a body to its end (at most `limit` bytes), keeping none of it.
async fn drain(body: Body, limit: usize) {
    use futures_util::StreamExt as _;
    let mut stream = body.into_data_stream();
    let mut seen = 0usize;
    while let Some(Ok(chunk)) = stream.next().await {
        seen += chunk.len();
        if seen > limit {
            return;
        }
    }
}

/// CORS for the one allowed origin; without one, no CORS headers (browsers then refuse cross-origin
/// reads) and preflights are refused.
///
/// Kept by hand rather than `tower_http::cors::CorsLayer`: that layer answers every preflight itself
/// (200, whatever the origin), while this service refuses a preflight from another origin with a JSON
/// 403 and answers the allowed one 204, as `docs/serve.md` and the tests say.
pub(crate) async fn cors(State(service): State<Arc<Service>>, req: Request, next: Next) -> Response {
    let origin = req.headers().get(header::ORIGIN).cloned();
    let allowed = service.config().cors_origin.as_deref();
    let matches = match (&origin, allowed) {
        (Some(o), Some(a)) => o.as_bytes() == a.as_bytes(),
        _ => false,
    };
    if req.method() == Method::OPTIONS {
        if !matches {
            return ApiError::forbidden("cross-origin requests are not allowed").into_response();
        }
        let mut r = StatusCode::NO_CONTENT.into_response();
        let h = r.headers_mut();
        if let Some(o) = origin {
            h.insert(header::ACCESS_CONTROL_ALLOW_ORIGIN, o);
        }
        h.insert(
            header::ACCESS_CONTROL_ALLOW_METHODS,
            HeaderValue::from_static("GET, POST, DELETE, OPTIONS"),
        );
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
    let text = axum::body::to_bytes(body, service.config().limits.max_rejection_text_bytes)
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
    let error = ApiError::new(status, message);
    let mut out = Response::new(Body::from(serde_json::to_vec(&error.body()).unwrap_or_default()));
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
    fn loopback_names_the_bound_address_and_allowed_hosts_are_this_servers_and_others_are_not() {
        let vlm = zing3d_vlm::VlmConfig::default()
            .resolve(&zing3d_vlm::VlmOverrides { backend: Some("sim".into()), ..Default::default() })
            .unwrap();
        let mut c = crate::ServerConfig::new(vlm);
        for h in ["127.0.0.1:8080", "localhost", "LOCALHOST:1", "[::1]:8080", "127.1.2.3", "app.localhost:9"]
        {
            assert!(host_allowed(h, &c), "{h}");
        }
        for h in [
            "attacker.example",
            "attacker.example:8080",
            "10.0.0.5:8080",
            "localhost.attacker.example",
            "[::2]:80",
        ] {
            assert!(!host_allowed(h, &c), "{h}");
        }
        c.bind = "10.0.0.5".parse().unwrap();
        c.allowed_hosts = vec!["Robot.lan".into()];
        assert!(host_allowed("10.0.0.5:8080", &c) && host_allowed("robot.lan:8080", &c));
        assert_eq!(host_name("[::1]:80"), "::1");
        assert_eq!(host_name("Example.COM"), "example.com");
    }

    #[test]
    fn the_bucket_refills_at_its_rate_and_caps_at_its_burst() {
        let limits = ServiceLimits { rate_per_s: 10.0, rate_burst: 3.0, ..ServiceLimits::default() };
        let l = RateLimiter::new(&limits);
        let ip: IpAddr = [127, 0, 0, 1].into();
        assert!(l.take(ip).is_ok() && l.take(ip).is_ok() && l.take(ip).is_ok());
        let wait = l.take(ip).unwrap_err();
        assert!(wait > 0.0 && wait <= 0.1 + 1e-9, "{wait}");
        let other: IpAddr = [10, 0, 0, 2].into();
        assert!(l.take(other).is_ok(), "clients have their own buckets");
    }

    #[test]
    fn idle_clients_are_forgotten_once_too_many_are_tracked() {
        // Buckets that refill within a nanosecond are full again by the next request.
        let limits = ServiceLimits {
            rate_per_s: 1e9,
            rate_burst: 1.0,
            max_tracked_clients: 2,
            ..ServiceLimits::default()
        };
        let l = RateLimiter::new(&limits);
        for i in 0..10u8 {
            assert!(l.take([10, 0, 0, i].into()).is_ok());
        }
        assert!(l.limiter.len() <= 3, "{}", l.limiter.len());
    }

    #[test]
    fn secrets_compare_whole() {
        assert!(same_secret(b"abcdef", b"abcdef"));
        assert!(!same_secret(b"abcdef", b"abcdeg"));
        assert!(!same_secret(b"abc", b"abcdef"));
    }

    #[test]
    fn the_query_token_is_decoded_as_a_form_value() {
        let req = |uri: &str| Request::builder().uri(uri).body(Body::empty()).unwrap();
        assert_eq!(request_token(&req("/e?x=1&access_token=a%20b+c%2F")).as_deref(), Some("a b c/"));
        assert_eq!(request_token(&req("/e?access_token=%zz%")).as_deref(), Some("%zz%"));
        assert_eq!(request_token(&req("/e?token=t")), None);
    }
}
