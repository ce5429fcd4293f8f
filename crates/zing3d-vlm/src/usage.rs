//! Per-call accounting and run totals.

use serde::{Deserialize, Serialize};

/// Token counts reported by the server for one call (0 where the server reports none).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct TokenUsage {
    /// Prompt tokens, images included.
    pub input_tokens: u64,
    /// Answer tokens (Gemini: candidates; thinking tokens are in `thinking_tokens`).
    pub output_tokens: u64,
    /// Thinking tokens, where the backend reports them separately (Gemini `thoughtsTokenCount`).
    pub thinking_tokens: u64,
}

/// How a call ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum CallStatus {
    /// The answer validated.
    Ok,
    /// The server answered, but the answer did not validate.
    InvalidAnswer,
    /// No answer (HTTP error, timeout, unreachable).
    Failed,
    /// Served from the on-disk cache; no request was made.
    Cached,
}

/// Accounting of one model call (one validation attempt of one chunk).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CallRecord {
    /// Chunk the call was for.
    pub chunk_index: usize,
    /// 0 for the first call of a chunk, 1 for the validation retry.
    pub attempt: u32,
    /// HTTP requests made for this call (1 + transport retries); 0 when cached or replayed.
    pub http_requests: u32,
    /// Wall time of the call, waits for retries and rate limits included, in milliseconds.
    pub latency_ms: f64,
    /// Token counts.
    pub tokens: TokenUsage,
    /// Images sent.
    pub images: usize,
    /// Size of the images sent, JPEG bytes before base64.
    pub image_bytes: usize,
    /// Size of the request body, in bytes.
    pub request_bytes: usize,
    /// How the call ended.
    pub status: CallStatus,
}

/// Totals over a run.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct UsageTotals {
    /// Model calls made (cache hits not counted).
    pub calls: usize,
    /// Calls served from the cache.
    pub cached_calls: usize,
    /// HTTP requests made, transport retries included.
    pub http_requests: u64,
    /// Sum of input tokens.
    pub input_tokens: u64,
    /// Sum of output tokens.
    pub output_tokens: u64,
    /// Sum of thinking tokens.
    pub thinking_tokens: u64,
    /// Images sent.
    pub images: usize,
    /// JPEG bytes sent.
    pub image_bytes: usize,
    /// Request body bytes sent.
    pub request_bytes: usize,
    /// Sum of call latencies, in milliseconds (exceeds wall time when calls overlap).
    pub latency_ms_sum: f64,
}

impl UsageTotals {
    /// Sums the records.
    #[must_use]
    pub fn from_records(records: &[CallRecord]) -> Self {
        let mut t = Self::default();
        for r in records {
            if r.status == CallStatus::Cached {
                t.cached_calls += 1;
                continue;
            }
            t.calls += 1;
            t.http_requests += u64::from(r.http_requests);
            t.input_tokens += r.tokens.input_tokens;
            t.output_tokens += r.tokens.output_tokens;
            t.thinking_tokens += r.tokens.thinking_tokens;
            t.images += r.images;
            t.image_bytes += r.image_bytes;
            t.request_bytes += r.request_bytes;
            t.latency_ms_sum += r.latency_ms;
        }
        t
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;

    #[test]
    fn totals_skip_cached_calls() {
        let rec = |status, tokens| CallRecord {
            chunk_index: 0,
            attempt: 0,
            http_requests: 2,
            latency_ms: 10.0,
            tokens: TokenUsage { input_tokens: tokens, output_tokens: 1, thinking_tokens: 0 },
            images: 3,
            image_bytes: 100,
            request_bytes: 200,
            status,
        };
        let t = UsageTotals::from_records(&[
            rec(CallStatus::Ok, 5),
            rec(CallStatus::Cached, 7),
            rec(CallStatus::InvalidAnswer, 1),
        ]);
        assert_eq!(t.calls, 2);
        assert_eq!(t.cached_calls, 1);
        assert_eq!(t.input_tokens, 6);
        assert_eq!(t.http_requests, 4);
        assert_eq!(t.images, 6);
    }
}
