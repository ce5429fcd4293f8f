//! Counters for `/metrics`, in the Prometheus text format (version 0.0.4).

use std::fmt::Write as _;
use std::sync::Mutex;
use std::sync::atomic::{AtomicI64, AtomicU64, Ordering};

/// Upper bounds of the VLM latency histogram, seconds.
const LATENCY_BUCKETS_S: [f64; 10] = [0.1, 0.25, 0.5, 1.0, 2.5, 5.0, 10.0, 30.0, 60.0, 300.0];

/// The service's counters.
#[derive(Debug, Default)]
pub struct Metrics {
    /// Frames acknowledged.
    pub frames_received: AtomicU64,
    /// Frames the stride kept.
    pub frames_kept: AtomicU64,
    /// Frames refused (bad fields, wrong sizes).
    pub frames_rejected: AtomicU64,
    /// Chunks applied to a graph.
    pub chunks_applied: AtomicU64,
    /// Chunks whose VLM call or answer failed.
    pub chunks_failed: AtomicU64,
    /// Chunks handed to the VLM workers and not applied yet.
    pub queue_depth: AtomicI64,
    /// Live sessions.
    pub sessions: AtomicI64,
    /// Event-stream subscribers.
    pub event_clients: AtomicI64,
    /// Requests answered, by status class (1xx..5xx).
    pub responses: [AtomicU64; 5],
    /// Requests refused by the rate limit.
    pub rate_limited: AtomicU64,
    /// Open connections.
    pub connections: AtomicI64,
    /// Requests refused because a bound was reached (bytes in flight, subscribers, VLM queries) or
    /// their body came too slowly.
    pub overloaded: AtomicU64,
    vlm: Mutex<Latency>,
}

#[derive(Debug, Default)]
struct Latency {
    count: u64,
    sum_s: f64,
    buckets: [u64; LATENCY_BUCKETS_S.len()],
}

impl Metrics {
    /// Records one VLM call's latency.
    pub fn record_call(&self, latency_s: f64) {
        let mut l = self.vlm.lock().unwrap_or_else(std::sync::PoisonError::into_inner);
        l.count += 1;
        l.sum_s += latency_s.max(0.0);
        for (i, b) in LATENCY_BUCKETS_S.iter().enumerate() {
            if latency_s <= *b {
                l.buckets[i] += 1;
            }
        }
    }

    /// Records a response's status.
    pub fn record_status(&self, status: u16) {
        let class = usize::from(status / 100).clamp(1, 5) - 1;
        self.responses[class].fetch_add(1, Ordering::Relaxed);
    }

    /// The Prometheus text.
    #[must_use]
    pub fn render(&self) -> String {
        let mut s = String::new();
        let mut counter = |name: &str, help: &str, v: u64| {
            let _ = write!(s, "# HELP {name} {help}\n# TYPE {name} counter\n{name} {v}\n");
        };
        counter(
            "zing3d_frames_received_total",
            "Frames acknowledged (durable).",
            self.frames_received.load(Ordering::Relaxed),
        );
        counter(
            "zing3d_frames_kept_total",
            "Frames the stride kept for mapping.",
            self.frames_kept.load(Ordering::Relaxed),
        );
        counter(
            "zing3d_frames_rejected_total",
            "Frames refused as invalid.",
            self.frames_rejected.load(Ordering::Relaxed),
        );
        counter(
            "zing3d_chunks_applied_total",
            "Chunks applied to a graph.",
            self.chunks_applied.load(Ordering::Relaxed),
        );
        counter(
            "zing3d_chunks_failed_total",
            "Chunks whose VLM call or answer failed.",
            self.chunks_failed.load(Ordering::Relaxed),
        );
        counter(
            "zing3d_rate_limited_total",
            "Requests refused by the rate limit.",
            self.rate_limited.load(Ordering::Relaxed),
        );
        counter(
            "zing3d_overloaded_total",
            "Requests refused at a bound (bytes in flight, subscribers, VLM queries) or cut off reading a slow body.",
            self.overloaded.load(Ordering::Relaxed),
        );
        let mut gauge = |name: &str, help: &str, v: i64| {
            let _ = write!(s, "# HELP {name} {help}\n# TYPE {name} gauge\n{name} {v}\n");
        };
        gauge(
            "zing3d_queue_depth",
            "Chunks waiting for the VLM or their turn.",
            self.queue_depth.load(Ordering::Relaxed),
        );
        gauge("zing3d_sessions", "Live sessions.", self.sessions.load(Ordering::Relaxed));
        gauge("zing3d_connections", "Open connections.", self.connections.load(Ordering::Relaxed));
        gauge(
            "zing3d_event_clients",
            "Event-stream subscribers.",
            self.event_clients.load(Ordering::Relaxed),
        );
        s += "# HELP zing3d_http_responses_total Responses by status class.\n# TYPE zing3d_http_responses_total counter\n";
        for (i, c) in self.responses.iter().enumerate() {
            let _ = writeln!(
                s,
                "zing3d_http_responses_total{{class=\"{}xx\"}} {}",
                i + 1,
                c.load(Ordering::Relaxed)
            );
        }
        let l = self.vlm.lock().unwrap_or_else(std::sync::PoisonError::into_inner);
        s += "# HELP zing3d_vlm_call_seconds VLM call latency.\n# TYPE zing3d_vlm_call_seconds histogram\n";
        for (b, n) in LATENCY_BUCKETS_S.iter().zip(l.buckets) {
            let _ = writeln!(s, "zing3d_vlm_call_seconds_bucket{{le=\"{b}\"}} {n}");
        }
        let _ = writeln!(s, "zing3d_vlm_call_seconds_bucket{{le=\"+Inf\"}} {}", l.count);
        let _ = writeln!(s, "zing3d_vlm_call_seconds_sum {}", l.sum_s);
        let _ = writeln!(s, "zing3d_vlm_call_seconds_count {}", l.count);
        s
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_text_format_has_types_buckets_and_counts() {
        let m = Metrics::default();
        m.frames_received.fetch_add(3, Ordering::Relaxed);
        m.record_call(0.3);
        m.record_call(7.0);
        m.record_status(404);
        let t = m.render();
        assert!(t.contains("# TYPE zing3d_frames_received_total counter\nzing3d_frames_received_total 3\n"));
        assert!(t.contains("zing3d_vlm_call_seconds_bucket{le=\"0.5\"} 1\n"));
        assert!(t.contains("zing3d_vlm_call_seconds_bucket{le=\"10\"} 2\n"));
        assert!(t.contains("zing3d_vlm_call_seconds_count 2\n"));
        assert!(t.contains("zing3d_http_responses_total{class=\"4xx\"} 1\n"));
    }
}
