//! Transport settings of the network backends, and the pieces of the transport that need no HTTP
//! stack: `Retry-After` parsing and timing a call. The transport itself (`HttpTransport`) is built
//! with the `http` feature.

use std::time::{Duration, Instant, SystemTime};

use serde::{Deserialize, Serialize};

use crate::error::{Error, Result};

/// Transport settings.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct TransportConfig {
    /// TCP/TLS connect timeout, in seconds.
    #[serde(alias = "connect_timeout_secs")]
    pub connect_timeout_s: f64,
    /// Timeout of a whole request (sending, waiting, reading the answer), in seconds.
    #[serde(alias = "request_timeout_secs")]
    pub request_timeout_s: f64,
    /// Retries after a transient failure (0: try once).
    pub max_retries: u32,
    /// First backoff, in milliseconds.
    pub backoff_initial_ms: u64,
    /// Largest backoff, in milliseconds.
    pub backoff_max_ms: u64,
    /// Largest `Retry-After` honoured, in seconds (longer ones are cut to this).
    #[serde(alias = "max_retry_after_secs")]
    pub max_retry_after_s: f64,
    /// Requests per minute over all calls of the backend, retries included (0: no limit).
    pub requests_per_minute: u32,
    /// Largest response body read, bytes; a longer one is refused (a bad response) without being read
    /// to the end.
    pub max_response_bytes: u64,
}

/// Default of [`TransportConfig::max_response_bytes`]: an answer near the model's output limit
/// (65,536 tokens, about 260 KB) takes well under 1 MB of response, escaping and metadata included.
pub const DEFAULT_MAX_RESPONSE_BYTES: u64 = 32 << 20;

impl Default for TransportConfig {
    fn default() -> Self {
        Self {
            connect_timeout_s: 10.0,
            request_timeout_s: 180.0,
            max_retries: 5,
            backoff_initial_ms: 1000,
            backoff_max_ms: 60_000,
            max_retry_after_s: 120.0,
            requests_per_minute: 0,
            max_response_bytes: DEFAULT_MAX_RESPONSE_BYTES,
        }
    }
}

impl TransportConfig {
    /// Checks ranges.
    ///
    /// # Errors
    /// [`Error::Config`] naming the bad key.
    pub fn validate(&self) -> Result<()> {
        let positive = |name: &str, v: f64| {
            if v.is_finite() && v > 0.0 {
                Ok(())
            } else {
                Err(Error::Config(format!("transport.{name} must be > 0, got {v}")))
            }
        };
        positive("connect_timeout_s", self.connect_timeout_s)?;
        positive("request_timeout_s", self.request_timeout_s)?;
        if !(self.max_retry_after_s.is_finite() && self.max_retry_after_s >= 0.0) {
            return Err(Error::Config("transport.max_retry_after_s must be >= 0".into()));
        }
        if self.max_response_bytes == 0 {
            return Err(Error::Config("transport.max_response_bytes must be > 0".into()));
        }
        if self.backoff_initial_ms > self.backoff_max_ms {
            return Err(Error::Config("transport.backoff_initial_ms must not exceed backoff_max_ms".into()));
        }
        Ok(())
    }
}

/// Parses a `Retry-After` value: delay seconds (integer or decimal) or an HTTP date.
#[must_use]
pub fn parse_retry_after(value: &str) -> Option<Duration> {
    let v = value.trim();
    if let Ok(secs) = v.parse::<f64>() {
        return (secs.is_finite() && secs >= 0.0).then(|| Duration::from_secs_f64(secs));
    }
    let when = httpdate::parse_http_date(v).ok()?;
    Some(when.duration_since(SystemTime::now()).unwrap_or(Duration::ZERO))
}

/// Measures the wall time of a future, in milliseconds.
pub(crate) async fn timed<T>(fut: impl std::future::Future<Output = T>) -> (T, f64) {
    let start = Instant::now();
    let out = fut.await;
    (out, start.elapsed().as_secs_f64() * 1000.0)
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;

    #[test]
    fn retry_after_forms() {
        assert_eq!(parse_retry_after("3"), Some(Duration::from_secs(3)));
        assert_eq!(parse_retry_after(" 0.5 "), Some(Duration::from_millis(500)));
        assert_eq!(parse_retry_after("-1"), None);
        assert_eq!(parse_retry_after("soon"), None);
        let future = SystemTime::now() + Duration::from_secs(30);
        let d = parse_retry_after(&httpdate::fmt_http_date(future)).unwrap();
        assert!(d <= Duration::from_secs(30) && d >= Duration::from_secs(28), "{d:?}");
        assert_eq!(parse_retry_after("Wed, 21 Oct 2015 07:28:00 GMT"), Some(Duration::ZERO));
    }

    #[test]
    fn config_validation() {
        assert!(TransportConfig::default().validate().is_ok());
        let bad = TransportConfig { request_timeout_s: 0.0, ..TransportConfig::default() };
        assert!(bad.validate().is_err());
    }
}
