//! Failed calls account for the requests the server saw; response bodies and answers have size limits.

use zing3d_vlm::{RunOptions, TransportConfig};

use crate::server::{Api, MockReply, MockServer, ServerSpec};
use crate::{answer, resolve, runner, synthetic_chunk};

const GEMINI_KEY: &str = "AIzaTEST-limits-key-0123456789";

#[test]
fn failed_calls_record_the_http_requests_the_server_saw() {
    let server = MockServer::start(ServerSpec::gemini(GEMINI_KEY), |_| MockReply::status(503, "overloaded"));
    let cfg = resolve("gemini", &server.base_url, None, &[("GEMINI_API_KEY", GEMINI_KEY)], |c| {
        c.transport.max_retries = 2;
    });
    let (outcomes, report) = runner(&cfg, RunOptions { concurrency: 1, ..RunOptions::default() })
        .run_collect(vec![synthetic_chunk(0, 1, 64, 48)]);
    assert!(outcomes[0].result.is_err());
    assert_eq!(server.num_requests(), 3);
    assert_eq!(outcomes[0].calls.iter().map(|c| c.http_requests).sum::<u32>(), 3);
    assert_eq!(report.totals.http_requests, 3);
    // A 400 is not retried: one request, recorded as one.
    let bad = MockServer::start(ServerSpec::gemini(GEMINI_KEY), |_| MockReply::status(400, "bad"));
    let cfg = resolve("gemini", &bad.base_url, None, &[("GEMINI_API_KEY", GEMINI_KEY)], |_| {});
    let (outcomes, _) = runner(&cfg, RunOptions::default()).run_collect(vec![synthetic_chunk(0, 1, 64, 48)]);
    assert_eq!(outcomes[0].calls.iter().map(|c| c.http_requests).sum::<u32>(), 1);
}

#[test]
fn response_bodies_over_the_limit_are_refused() {
    let server = MockServer::start(ServerSpec::gemini(GEMINI_KEY), |r| {
        MockReply::ok(Api::Gemini, &answer(r.frame_names.len(), &"x".repeat(20_000)))
    });
    let cfg = resolve("gemini", &server.base_url, None, &[("GEMINI_API_KEY", GEMINI_KEY)], |c| {
        c.transport = TransportConfig { max_response_bytes: 4096, ..c.transport.clone() };
    });
    let (outcomes, _) = runner(&cfg, RunOptions::default()).run_collect(vec![synthetic_chunk(0, 1, 64, 48)]);
    let failure = outcomes[0].result.as_ref().unwrap_err();
    assert!(failure.reason.contains("over the limit of 4096 bytes"), "{}", failure.reason);
    assert!(failure.reason.contains("max_response_bytes"), "{}", failure.reason);
}

#[test]
fn answers_over_the_limits_fail_or_are_cut_with_a_warning() {
    let server = MockServer::start(ServerSpec::gemini(GEMINI_KEY), |r| {
        MockReply::ok(Api::Gemini, &answer(r.frame_names.len(), "ok"))
    });
    let cfg = resolve("gemini", &server.base_url, None, &[("GEMINI_API_KEY", GEMINI_KEY)], |c| {
        c.limits.max_objects = 1;
        c.validation_retries = 0;
    });
    let run = zing3d_vlm::VlmRunner::from_config(&cfg).unwrap();
    let (outcomes, _) = run.run_collect(vec![synthetic_chunk(0, 2, 64, 48)]);
    let graph = outcomes[0].result.as_ref().unwrap();
    assert_eq!(graph.objects.len(), 1);
    assert!(graph.warnings.iter().any(|w| w.contains("limits.max_objects")), "{:?}", graph.warnings);
    let cfg = resolve("gemini", &server.base_url, None, &[("GEMINI_API_KEY", GEMINI_KEY)], |c| {
        c.limits.max_answer_bytes = 10;
        c.validation_retries = 0;
    });
    let run = zing3d_vlm::VlmRunner::from_config(&cfg).unwrap();
    let (outcomes, _) = run.run_collect(vec![synthetic_chunk(0, 2, 64, 48)]);
    let failure = outcomes[0].result.as_ref().unwrap_err();
    assert!(failure.reason.contains("max_answer_bytes"), "{}", failure.reason);
    // A limit of zero is a configuration error.
    let mut bad = zing3d_vlm::VlmConfig::default();
    bad.limits.max_relations = 0;
    assert!(bad.validate().unwrap_err().to_string().contains("limits.max_relations"));
}
