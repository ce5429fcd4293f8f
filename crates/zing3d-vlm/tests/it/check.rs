//! `vlm_check` diagnoses.

use zing3d_vlm::{Diagnosis, vlm_check};

use crate::server::{Api, MockReply, MockServer, ServerSpec};
use crate::{data_dir, resolve};

const KEY: &str = "AIzaCHECK-key-777";

#[test]
fn check_succeeds_with_latency_and_tokens() {
    // The check asks for plain text, so no schema is expected.
    let spec = ServerSpec { expect_schema: false, ..ServerSpec::gemini(KEY) };
    let server = MockServer::start(spec, |_| MockReply::ok(Api::Gemini, "grey"));
    let cfg = resolve("gemini", &server.base_url, None, &[("GEMINI_API_KEY", KEY)], |_| {});
    let report = vlm_check(&cfg);
    server.assert_no_violations();
    assert!(report.ok(), "{:?}", report.diagnosis);
    assert_eq!(report.model, "gemini-2.5-flash");
    assert_eq!(report.tokens.input_tokens, 1000);
    assert!(report.latency_ms > 0.0);
    assert_eq!(report.answer_excerpt.as_deref(), Some("grey"));
}

#[test]
fn check_diagnoses_no_key() {
    let cfg = resolve("gemini", "http://127.0.0.1:9", None, &[], |_| {});
    assert_eq!(vlm_check(&cfg).diagnosis, Some(Diagnosis::NoKey { env_var: "GEMINI_API_KEY".into() }));
}

#[test]
fn check_diagnoses_bad_key_and_wrong_model() {
    let server = MockServer::start(ServerSpec::gemini(KEY), |r| {
        if r.path.contains("no-such-model") {
            MockReply::status(404, "models/no-such-model is not found")
        } else {
            MockReply::status(400, "API key not valid. Please pass a valid API key. API_KEY_INVALID")
        }
    });
    let cfg = resolve("gemini", &server.base_url, None, &[("GEMINI_API_KEY", "wrong-key-xyz")], |_| {});
    match vlm_check(&cfg).diagnosis {
        Some(Diagnosis::BadKey { status: 400, detail }) => assert!(!detail.contains("wrong-key-xyz")),
        other => panic!("{other:?}"),
    }
    let cfg = resolve("gemini", &server.base_url, Some("no-such-model"), &[("GEMINI_API_KEY", KEY)], |_| {});
    assert!(matches!(vlm_check(&cfg).diagnosis, Some(Diagnosis::WrongModel { .. })));

    let server =
        MockServer::start(ServerSpec::openai("m", Some("k")), |_| MockReply::status(401, "invalid api key"));
    let cfg = resolve("openai", &server.base_url, Some("m"), &[("OPENAI_API_KEY", "k2")], |_| {});
    assert!(matches!(vlm_check(&cfg).diagnosis, Some(Diagnosis::BadKey { status: 401, .. })));
    let cfg = resolve("openai", &server.base_url, Some("m"), &[], |_| {});
    assert!(matches!(vlm_check(&cfg).diagnosis, Some(Diagnosis::NoKey { .. })));
}

#[test]
fn check_diagnoses_unreachable() {
    // A port that was just free: nothing listens there.
    let port = std::net::TcpListener::bind("127.0.0.1:0").unwrap().local_addr().unwrap().port();
    let cfg = resolve("openai", &format!("http://127.0.0.1:{port}/v1"), Some("m"), &[], |_| {});
    let report = vlm_check(&cfg);
    assert!(matches!(report.diagnosis, Some(Diagnosis::Unreachable { .. })), "{:?}", report.diagnosis);
    assert!(report.diagnosis.unwrap().to_string().contains("cannot reach"));
}

#[test]
fn check_of_replay_reads_chunk_00() {
    let dir = data_dir().join("icl_livingroom1/reference_2dsg");
    let cfg = resolve(&format!("replay:{}", dir.display()), "http://unused", None, &[], |_| {});
    let report = vlm_check(&cfg);
    assert!(report.ok(), "{:?}", report.diagnosis);
    assert!(report.answer_excerpt.unwrap().starts_with('{'));
}
