//! HTTP transport shared by the network backends: timeouts, retries with exponential backoff and
//! jitter on 429 and 5xx (honouring `Retry-After`), and a requests-per-minute limit.
//!
//! Retry schedule: attempt `n` (0-based) that failed transiently waits `Retry-After` when the
//! server sent one (capped at `max_retry_after_s`), otherwise
//! `uniform(0.5, 1.0) * min(backoff_max_ms, backoff_initial_ms * 2^n)`. Timeouts and broken
//! connections are retried like 5xx. Other 4xx are returned at once.

use std::sync::{Arc, Once};
use std::time::Duration;

use rand::Rng as _;
use tokio::sync::Mutex;

use crate::error::{Error, Result, redact};
use crate::transport_config::{TransportConfig, parse_retry_after};

/// Most characters of an error body kept in [`Error::Http`].
const ERROR_BODY_CHARS: usize = 500;

impl TransportConfig {
    /// Backoff before retry `attempt` (0-based), jittered, without `Retry-After`.
    #[must_use]
    pub fn backoff(&self, attempt: u32) -> Duration {
        let exp = self.backoff_initial_ms.saturating_mul(1u64 << attempt.min(30)).min(self.backoff_max_ms);
        let jitter: f64 = rand::rng().random_range(0.5..=1.0);
        #[allow(clippy::cast_precision_loss)]
        Duration::from_secs_f64(exp as f64 * jitter / 1000.0)
    }
}

/// Spaces request starts at least `60 / rpm` seconds apart.
#[derive(Debug)]
struct RateLimiter {
    interval: Option<Duration>,
    next_slot: Mutex<Option<tokio::time::Instant>>,
}

impl RateLimiter {
    fn new(requests_per_minute: u32) -> Self {
        Self {
            interval: (requests_per_minute > 0)
                .then(|| Duration::from_secs_f64(60.0 / f64::from(requests_per_minute))),
            next_slot: Mutex::new(None),
        }
    }

    async fn acquire(&self) {
        let Some(interval) = self.interval else {
            return;
        };
        let slot = {
            let mut next = self.next_slot.lock().await;
            let now = tokio::time::Instant::now();
            let slot = next.map_or(now, |n| n.max(now));
            *next = Some(slot + interval);
            slot
        };
        tokio::time::sleep_until(slot).await;
    }
}

/// Installs the ring crypto provider for rustls once per process (harmless if one is installed).
pub fn install_crypto_provider() {
    static ONCE: Once = Once::new();
    ONCE.call_once(|| {
        // Err means another provider is already installed, which is fine. ring is chosen over
        // aws-lc-rs for build time (see shared/CRATES.md); rustls 0.23.48 deprecates it only
        // for lacking post-quantum key exchange.
        #[allow(deprecated)]
        let provider = rustls::crypto::ring::default_provider();
        let _ = provider.install_default();
    });
}

/// A JSON POST answered successfully.
#[derive(Debug, Clone)]
pub struct JsonResponse {
    /// Parsed body.
    pub body: serde_json::Value,
    /// HTTP requests made (1 + retries).
    pub http_requests: u32,
}

/// An HTTP client with the retry and rate-limit policy of [`TransportConfig`].
#[derive(Debug, Clone)]
pub struct HttpTransport {
    backend: String,
    client: reqwest::Client,
    cfg: TransportConfig,
    limiter: Arc<RateLimiter>,
    secrets: Vec<String>,
}

impl HttpTransport {
    /// Builds the client. `secrets` are redacted from every error message.
    ///
    /// # Errors
    /// [`Error::Config`] when the settings are invalid or the TLS stack cannot start.
    pub fn new(backend: &str, cfg: TransportConfig, secrets: Vec<String>) -> Result<Self> {
        cfg.validate()?;
        install_crypto_provider();
        let client = reqwest::Client::builder()
            .connect_timeout(Duration::from_secs_f64(cfg.connect_timeout_s))
            .timeout(Duration::from_secs_f64(cfg.request_timeout_s))
            .user_agent(concat!("zing3d-vlm/", env!("CARGO_PKG_VERSION")))
            .build()
            .map_err(|e| Error::Config(format!("cannot build HTTP client: {e}")))?;
        Ok(Self {
            backend: backend.to_owned(),
            limiter: Arc::new(RateLimiter::new(cfg.requests_per_minute)),
            client,
            cfg,
            secrets: secrets.into_iter().filter(|s| !s.is_empty()).collect(),
        })
    }

    /// `text` with this client's secrets redacted ([`redact`]).
    pub(crate) fn redact(&self, text: &str) -> String {
        let secrets: Vec<&str> = self.secrets.iter().map(String::as_str).collect();
        redact(text, &secrets)
    }

    /// `e` with this client's secrets redacted from its texts: for errors and answers built from what
    /// the provider said (a block reason, a refusal, the answer itself).
    pub(crate) fn redact_error(&self, e: Error) -> Error {
        let secrets: Vec<&str> = self.secrets.iter().map(String::as_str).collect();
        e.redacted(&secrets)
    }

    /// POSTs `body` (JSON bytes) to `url` with `headers`, retrying transient failures.
    ///
    /// # Errors
    /// [`Error::Http`] (non-success status after retries), [`Error::Timeout`],
    /// [`Error::Unreachable`], or [`Error::BadResponse`] when a 2xx body is not JSON.
    pub async fn post_json(
        &self,
        url: &str,
        headers: &[(&str, &str)],
        body: Vec<u8>,
    ) -> Result<JsonResponse> {
        let mut attempt = 0u32;
        loop {
            self.limiter.acquire().await;
            let outcome = self.try_once(url, headers, body.clone()).await;
            let requests = attempt + 1;
            let (err, retry_after) = match outcome {
                Ok(value) => {
                    return Ok(JsonResponse { body: value, http_requests: requests });
                }
                Err((err, retry_after)) => (err, retry_after),
            };
            if !err.is_transient() || attempt >= self.cfg.max_retries {
                return Err(err.with_requests(requests));
            }
            let wait = retry_after.map_or_else(
                || self.cfg.backoff(attempt),
                |d| d.min(Duration::from_secs_f64(self.cfg.max_retry_after_s)),
            );
            tracing::warn!(
                backend = %self.backend,
                attempt = requests,
                wait_ms = wait.as_millis(),
                error = %err,
                "transient failure; retrying"
            );
            tokio::time::sleep(wait).await;
            attempt += 1;
        }
    }

    async fn try_once(
        &self,
        url: &str,
        headers: &[(&str, &str)],
        body: Vec<u8>,
    ) -> std::result::Result<serde_json::Value, (Error, Option<Duration>)> {
        let mut req =
            self.client.post(url).header(reqwest::header::CONTENT_TYPE, "application/json").body(body);
        for (k, v) in headers {
            req = req.header(*k, *v);
        }
        let resp = req.send().await.map_err(|e| (self.transport_error(e), None))?;
        let status = resp.status();
        let retry_after = resp
            .headers()
            .get(reqwest::header::RETRY_AFTER)
            .and_then(|v| v.to_str().ok())
            .and_then(parse_retry_after);
        let text = self.read_body(resp).await.map_err(|e| (e, None))?;
        if !status.is_success() {
            // Redacted before the cut: a cut through the key would leave a prefix of it.
            let body: String = self.redact(&text).chars().take(ERROR_BODY_CHARS).collect();
            return Err((
                Error::Http { backend: self.backend.clone(), status: status.as_u16(), body, requests: 1 },
                retry_after,
            ));
        }
        serde_json::from_str(&text).map_err(|e| {
            (
                Error::BadResponse {
                    backend: self.backend.clone(),
                    detail: format!("body is not JSON: {e}"),
                    requests: 1,
                },
                None,
            )
        })
    }

    fn transport_error(&self, e: reqwest::Error) -> Error {
        let is_timeout = e.is_timeout();
        // Without the URL: it may carry query parameters; the chain keeps the cause.
        let e = e.without_url();
        let mut detail = e.to_string();
        let mut source = std::error::Error::source(&e);
        while let Some(s) = source {
            detail.push_str(": ");
            detail.push_str(&s.to_string());
            source = s.source();
        }
        let detail = self.redact(&detail);
        if is_timeout {
            Error::Timeout { backend: self.backend.clone(), detail, requests: 1 }
        } else {
            Error::Unreachable { backend: self.backend.clone(), detail, requests: 1 }
        }
    }

    /// Reads a response body of at most [`TransportConfig::max_response_bytes`], as text (lossy UTF-8).
    async fn read_body(&self, mut resp: reqwest::Response) -> Result<String> {
        let cap = self.cfg.max_response_bytes;
        let too_long = |n: u64| Error::BadResponse {
            backend: self.backend.clone(),
            detail: format!(
                "response body of {n} bytes or more is over the limit of {cap} bytes (transport.max_response_bytes)"
            ),
            requests: 1,
        };
        if let Some(n) = resp.content_length().filter(|&n| n > cap) {
            return Err(too_long(n));
        }
        let mut body: Vec<u8> = Vec::new();
        while let Some(piece) = resp.chunk().await.map_err(|e| self.transport_error(e))? {
            if body.len() as u64 + piece.len() as u64 > cap {
                return Err(too_long(body.len() as u64 + piece.len() as u64));
            }
            body.extend_from_slice(&piece);
        }
        Ok(match String::from_utf8(body) {
            Ok(text) => text,
            Err(e) => String::from_utf8_lossy(e.as_bytes()).into_owned(),
        })
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;

    #[test]
    fn backoff_grows_and_is_capped() {
        let cfg =
            TransportConfig { backoff_initial_ms: 100, backoff_max_ms: 1000, ..TransportConfig::default() };
        for attempt in 0..10 {
            let d = cfg.backoff(attempt).as_secs_f64() * 1000.0;
            let cap = (100.0 * 2f64.powi(attempt as i32)).min(1000.0);
            assert!(d >= cap * 0.5 - 1e-6 && d <= cap + 1e-6, "attempt {attempt}: {d}");
        }
    }

    #[tokio::test(flavor = "current_thread", start_paused = true)]
    async fn rate_limiter_spaces_requests() {
        let limiter = RateLimiter::new(120); // one every 0.5 s
        let start = tokio::time::Instant::now();
        for _ in 0..5 {
            limiter.acquire().await;
        }
        let elapsed = start.elapsed();
        assert!(elapsed >= Duration::from_millis(2000), "{elapsed:?}");
        assert!(elapsed < Duration::from_millis(2100), "{elapsed:?}");
    }
}
