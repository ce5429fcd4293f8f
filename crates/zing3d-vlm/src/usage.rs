//! Per-call accounting and run totals.

use serde::{Deserialize, Serialize};

/// Token counts of one call: what the server reported, and estimates of what it did not
/// ([`crate::tokens`]; `estimated` says whether any count is one).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct TokenUsage {
    /// Prompt tokens, images included (`input_image_tokens + input_text_tokens` when those are known).
    pub input_tokens: u64,
    /// Answer tokens (Gemini: candidates; thinking tokens are in `thinking_tokens`).
    pub output_tokens: u64,
    /// Thinking tokens, where the backend reports them separately (Gemini `thoughtsTokenCount`).
    pub thinking_tokens: u64,
    /// Of the input, the images' tokens (Gemini reports them per modality; otherwise estimated).
    #[serde(default)]
    pub input_image_tokens: u64,
    /// Of the input, the text's tokens (prompt, captions, schema, retry turns).
    #[serde(default)]
    pub input_text_tokens: u64,
    /// Whether any count here is an estimate rather than the server's.
    #[serde(default)]
    pub estimated: bool,
}

impl TokenUsage {
    /// Fills what the server did not report: `images` and `text` are the estimated input tokens of the
    /// call's images and text, `answer` the answer text. Reported counts are kept; a reported input
    /// total without a per-modality split is split by the estimate (images first, the rest text).
    #[must_use]
    pub fn completed(mut self, images: u64, text: u64, answer: &str) -> Self {
        if self.input_tokens == 0 {
            self.input_image_tokens = images;
            self.input_text_tokens = text;
            self.input_tokens = images + text;
            self.estimated |= self.input_tokens > 0;
        } else if self.input_image_tokens + self.input_text_tokens != self.input_tokens {
            self.input_image_tokens = images.min(self.input_tokens);
            self.input_text_tokens = self.input_tokens - self.input_image_tokens;
            self.estimated = true;
        }
        if self.output_tokens == 0 && !answer.is_empty() {
            self.output_tokens = crate::tokens::text_tokens(answer);
            self.estimated = true;
        }
        self
    }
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
    /// Images of the call (for a backend that takes none, a simulator or a replay, the frames it was
    /// handed).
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
    /// Of the input, the images' tokens.
    #[serde(default)]
    pub input_image_tokens: u64,
    /// Of the input, the text's tokens.
    #[serde(default)]
    pub input_text_tokens: u64,
    /// Whether any count in the sums is an estimate ([`TokenUsage::estimated`]).
    #[serde(default)]
    pub tokens_estimated: bool,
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
            t.input_image_tokens += r.tokens.input_image_tokens;
            t.input_text_tokens += r.tokens.input_text_tokens;
            t.tokens_estimated |= r.tokens.estimated;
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
            tokens: TokenUsage { input_tokens: tokens, output_tokens: 1, ..TokenUsage::default() },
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

    #[test]
    fn completed_keeps_reported_counts_and_estimates_the_rest() {
        // Nothing reported (a simulator, a server without usage): all estimated.
        let none = TokenUsage::default().completed(1032, 300, "abcdefgh");
        assert_eq!((none.input_tokens, none.input_image_tokens, none.input_text_tokens), (1332, 1032, 300));
        assert_eq!(none.output_tokens, 2);
        assert!(none.estimated);
        // A total without a split (OpenAI-style usage): split by the estimate.
        let total = TokenUsage { input_tokens: 1500, output_tokens: 90, ..TokenUsage::default() }
            .completed(1032, 300, "x");
        assert_eq!(
            (total.input_tokens, total.input_image_tokens, total.input_text_tokens),
            (1500, 1032, 468)
        );
        assert_eq!(total.output_tokens, 90);
        assert!(total.estimated);
        // Everything reported (Gemini's per-modality details): untouched.
        let full = TokenUsage {
            input_tokens: 1400,
            output_tokens: 90,
            input_image_tokens: 1290,
            input_text_tokens: 110,
            ..TokenUsage::default()
        };
        assert_eq!(full.completed(1032, 300, "x"), full);
    }
}
