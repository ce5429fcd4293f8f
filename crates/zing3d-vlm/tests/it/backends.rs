//! Gemini and OpenAI backends against the checking test server.

use std::sync::atomic::{AtomicUsize, Ordering};
use std::time::{Duration, Instant};

use waits::retry_waits_ms;

use zing3d_vlm::{CallStatus, RunOptions};

use crate::server::{Api, MockReply, MockServer, ServerSpec};
use crate::{answer, resolve, runner, synthetic_chunk};

const GEMINI_KEY: &str = "AIzaTEST-gemini-key-0123456789";
const OPENAI_KEY: &str = "sk-test-openai-key-9876543210";

fn gemini_runner(server: &MockServer, opts: RunOptions) -> zing3d_vlm::VlmRunner {
    let cfg = resolve("gemini", &server.base_url, None, &[("GEMINI_API_KEY", GEMINI_KEY)], |_| {});
    runner(&cfg, opts)
}

#[test]
fn gemini_success_checks_the_request_and_accounts_usage() {
    let server = MockServer::start(ServerSpec::gemini(GEMINI_KEY), |r| {
        MockReply::ok(Api::Gemini, &answer(r.frame_names.len(), "ok"))
    });
    let runner = gemini_runner(&server, RunOptions::default());
    let (outcomes, report) = runner.run_collect(vec![synthetic_chunk(0, 3, 64, 48)]);
    server.assert_no_violations();
    let graph = outcomes[0].result.as_ref().unwrap();
    assert_eq!(graph.objects.len(), 2);
    assert_eq!(graph.objects[0].views.len(), 3);
    // [100, 100, 400, 500] on 0..1000 of 64x48 -> x 6.4..32, y 4.8..19.2.
    let b = graph.objects[0].views[0].box_px;
    assert!((b.x_min - 6.4).abs() < 1e-9 && (b.x_max - 32.0).abs() < 1e-9);
    assert!((b.y_min - 4.8).abs() < 1e-9 && (b.y_max - 19.2).abs() < 1e-9);
    let req = &server.requests()[0];
    assert_eq!(req.frame_names, vec!["c00_f0", "c00_f1", "c00_f2"]);
    assert!(req.text.contains("[ymin, xmin, ymax, xmax]"));
    let gc = &req.body["generationConfig"];
    assert_eq!(gc["responseJsonSchema"]["type"], "object");
    assert_eq!(report.totals.input_tokens, 1000);
    assert_eq!(report.totals.output_tokens, 200);
    assert_eq!(report.totals.images, 3);
    assert!(report.totals.image_bytes > 0 && report.totals.request_bytes > report.totals.image_bytes);
    assert_eq!(report.prompt_version, "chunk_2dsg.v2");
    assert_eq!(report.calls[0].http_requests, 1);
    assert!(report.calls[0].latency_ms > 0.0);
}

#[test]
fn gemini_thinking_budget_and_temperature_are_sent() {
    let server = MockServer::start(ServerSpec::gemini(GEMINI_KEY), |r| {
        MockReply::ok(Api::Gemini, &answer(r.frame_names.len(), "t"))
    });
    let cfg = resolve("gemini", &server.base_url, None, &[("GEMINI_API_KEY", GEMINI_KEY)], |c| {
        c.thinking_budget = Some(0);
        c.temperature = 0.4;
    });
    let (outcomes, _) = runner(&cfg, RunOptions::default()).run_collect(vec![synthetic_chunk(0, 1, 32, 32)]);
    assert!(outcomes[0].result.is_ok());
    let gc = &server.requests()[0].body["generationConfig"];
    assert_eq!(gc["thinkingConfig"]["thinkingBudget"], 0);
    assert!((gc["temperature"].as_f64().unwrap() - 0.4).abs() < 1e-6);
}

#[test]
fn fenced_json_is_accepted() {
    let server = MockServer::start(ServerSpec::gemini(GEMINI_KEY), |r| {
        let text =
            format!("Sure! Here is the graph:\n```json\n{}\n```", answer(r.frame_names.len(), "fenced"));
        MockReply::ok(Api::Gemini, &text)
    });
    let (outcomes, report) =
        gemini_runner(&server, RunOptions::default()).run_collect(vec![synthetic_chunk(0, 2, 32, 32)]);
    let graph = outcomes[0].result.as_ref().unwrap();
    assert_eq!(graph.objects[0].label, "chair fenced");
    assert_eq!(server.num_requests(), 1, "fenced JSON needs no retry");
    assert!(report.warnings.iter().any(|w| w.contains("code fences")));
}

#[test]
fn truncated_json_keeps_complete_objects() {
    let server = MockServer::start(ServerSpec::gemini(GEMINI_KEY), |r| {
        let full = answer(r.frame_names.len(), "cut");
        let cut = full.find("\"label\": \"table\"").unwrap() + 12;
        MockReply::ok(Api::Gemini, &full[..cut])
    });
    let (outcomes, _) =
        gemini_runner(&server, RunOptions::default()).run_collect(vec![synthetic_chunk(0, 2, 32, 32)]);
    let graph = outcomes[0].result.as_ref().unwrap();
    assert_eq!(graph.objects.len(), 1);
    assert_eq!(graph.objects[0].label, "chair cut");
    assert!(graph.relations.is_empty());
    assert_eq!(server.num_requests(), 1);
}

#[test]
fn schema_violation_is_retried_with_the_error_then_recorded_as_failed() {
    let bad = r#"{"room_type": "kitchen", "objects": [{"id": "first", "label": 7, "boxes": "none"}]}"#;
    let server = MockServer::start(ServerSpec::gemini(GEMINI_KEY), move |_| MockReply::ok(Api::Gemini, bad));
    let (outcomes, report) = gemini_runner(&server, RunOptions::default())
        .run_collect(vec![synthetic_chunk(0, 2, 32, 32), synthetic_chunk(1, 2, 32, 32)]);
    server.assert_no_violations();
    assert_eq!(server.num_requests(), 4, "one retry per chunk");
    let requests = server.requests();
    let retry = requests.iter().find(|r| r.body["contents"].as_array().unwrap().len() == 3).unwrap();
    assert!(retry.text.contains("could not be used"), "{}", retry.text);
    assert!(retry.text.contains("objects[0]"), "the validation error is fed back: {}", retry.text);
    assert_eq!(retry.body["contents"][1]["role"], "model");
    assert_eq!(retry.body["contents"][1]["parts"][0]["text"], bad);
    for o in &outcomes {
        let failure = o.result.as_ref().unwrap_err();
        assert!(failure.reason.contains("invalid answer after 2 attempts"), "{}", failure.reason);
        assert_eq!(failure.last_answer.as_deref(), Some(bad));
        assert_eq!(o.calls.len(), 2);
        assert!(o.calls.iter().all(|c| c.status == CallStatus::InvalidAnswer));
    }
    assert_eq!(report.failed.len(), 2);
    assert_eq!(report.chunks_ok, 0);
}

#[test]
fn schema_violation_then_valid_answer_succeeds() {
    let server = MockServer::start(ServerSpec::gemini(GEMINI_KEY), |r| {
        if r.seq == 0 {
            MockReply::ok(Api::Gemini, r#"{"objects": []}"#)
        } else {
            assert!(r.text.contains("missing key room_type"));
            MockReply::ok(Api::Gemini, &answer(r.frame_names.len(), "second"))
        }
    });
    let (outcomes, report) =
        gemini_runner(&server, RunOptions::default()).run_collect(vec![synthetic_chunk(0, 2, 32, 32)]);
    let graph = outcomes[0].result.as_ref().unwrap();
    assert_eq!(graph.objects[0].label, "chair second");
    assert_eq!(report.totals.calls, 2);
    assert_eq!(report.totals.input_tokens, 2000);
}

#[test]
fn retry_after_on_429_is_honoured() {
    const MARKER: &str = "RESOURCE_EXHAUSTED (retry-after test)";
    waits::record();
    let server = MockServer::start(ServerSpec::gemini(GEMINI_KEY), |r| {
        if r.seq == 0 {
            MockReply::status(429, MARKER).with_header("retry-after", "1")
        } else {
            MockReply::ok(Api::Gemini, &answer(r.frame_names.len(), "after"))
        }
    });
    let start = Instant::now();
    let (outcomes, report) =
        gemini_runner(&server, RunOptions::default()).run_collect(vec![synthetic_chunk(0, 1, 32, 32)]);
    let elapsed = start.elapsed();
    assert!(outcomes[0].result.is_ok());
    // The one retry waited the server's Retry-After (1 s), not the 5-10 ms backoff of the test transport;
    // a sleep never ends early, so the run took at least that long.
    assert_eq!(retry_waits_ms(MARKER), [1000]);
    assert!(elapsed >= Duration::from_millis(1000), "waited only {elapsed:?}");
    assert_eq!(report.calls[0].http_requests, 2);
}

#[test]
fn retry_after_is_capped_at_max_retry_after_s() {
    const MARKER: &str = "RESOURCE_EXHAUSTED (retry-after cap test)";
    waits::record();
    let server = MockServer::start(ServerSpec::gemini(GEMINI_KEY), |r| {
        if r.seq == 0 {
            MockReply::status(429, MARKER).with_header("retry-after", "3600")
        } else {
            MockReply::ok(Api::Gemini, &answer(r.frame_names.len(), "capped"))
        }
    });
    let cfg = resolve("gemini", &server.base_url, None, &[("GEMINI_API_KEY", GEMINI_KEY)], |c| {
        c.transport.max_retry_after_s = 0.2;
    });
    let (outcomes, report) =
        runner(&cfg, RunOptions::default()).run_collect(vec![synthetic_chunk(0, 1, 32, 32)]);
    assert!(outcomes[0].result.is_ok());
    assert_eq!(retry_waits_ms(MARKER), [200], "an hour's Retry-After is cut to max_retry_after_s");
    assert_eq!(report.calls[0].http_requests, 2);
}

#[test]
fn server_errors_are_retried_with_backoff() {
    const MARKER: &str = "internal (backoff test)";
    waits::record();
    let server = MockServer::start(ServerSpec::gemini(GEMINI_KEY), |r| {
        if r.seq < 2 {
            MockReply::status(500, MARKER)
        } else {
            MockReply::ok(Api::Gemini, &answer(r.frame_names.len(), "late"))
        }
    });
    let (outcomes, report) =
        gemini_runner(&server, RunOptions::default()).run_collect(vec![synthetic_chunk(0, 1, 32, 32)]);
    assert!(outcomes[0].result.is_ok());
    assert_eq!(report.calls[0].http_requests, 3);
    assert_eq!(report.totals.http_requests, 3);
    // Exponential backoff with jitter in [0.5, 1]: 10 ms then 20 ms (fast_transport's backoff_initial_ms),
    // as whole milliseconds.
    let waits = retry_waits_ms(MARKER);
    assert_eq!(waits.len(), 2, "{waits:?}");
    assert!((5..=10).contains(&waits[0]) && (10..=20).contains(&waits[1]), "{waits:?}");
}

#[test]
fn persistent_errors_fail_the_chunk_and_the_run_goes_on() {
    let server = MockServer::start(ServerSpec::gemini(GEMINI_KEY), |r| {
        if r.frame_names.first().is_some_and(|n| n.starts_with("c00")) {
            MockReply::status(503, "overloaded")
        } else {
            MockReply::ok(Api::Gemini, &answer(r.frame_names.len(), "fine"))
        }
    });
    let (outcomes, report) = gemini_runner(&server, RunOptions { concurrency: 1, ..RunOptions::default() })
        .run_collect(vec![synthetic_chunk(0, 1, 32, 32), synthetic_chunk(1, 1, 32, 32)]);
    let failure = outcomes[0].result.as_ref().unwrap_err();
    assert!(failure.reason.contains("HTTP 503"), "{}", failure.reason);
    assert!(outcomes[1].result.is_ok());
    assert_eq!(report.failed.len(), 1);
    assert_eq!(report.failed[0].chunk_index, 0);
    // 1 + max_retries (3) requests for the failing chunk, 1 for the other.
    assert_eq!(server.num_requests(), 5);
}

#[test]
fn bad_request_is_not_retried() {
    let server = MockServer::start(ServerSpec::gemini(GEMINI_KEY), |_| MockReply::status(400, "bad schema"));
    let (outcomes, _) =
        gemini_runner(&server, RunOptions::default()).run_collect(vec![synthetic_chunk(0, 1, 32, 32)]);
    assert!(outcomes[0].result.as_ref().unwrap_err().reason.contains("HTTP 400"));
    assert_eq!(server.num_requests(), 1);
}

#[test]
fn timeouts_are_reported() {
    let server = MockServer::start(ServerSpec::gemini(GEMINI_KEY), |r| {
        MockReply::ok(Api::Gemini, &answer(r.frame_names.len(), "slow")).delayed(Duration::from_millis(1500))
    });
    let cfg = resolve("gemini", &server.base_url, None, &[("GEMINI_API_KEY", GEMINI_KEY)], |c| {
        c.transport.request_timeout_s = 0.3;
        c.transport.max_retries = 1;
    });
    let (outcomes, _) = runner(&cfg, RunOptions::default()).run_collect(vec![synthetic_chunk(0, 1, 32, 32)]);
    // The server answers validly, but only after 1.5 s: a failure saying "timed out" is the 0.3 s
    // timeout cutting both attempts short (no wall-clock bound needed).
    let failure = outcomes[0].result.as_ref().unwrap_err();
    assert!(failure.reason.contains("timed out"), "{}", failure.reason);
    assert_eq!(server.num_requests(), 2, "a timeout is retried once");
}

#[test]
fn keys_never_appear_in_errors() {
    // A hostile server that echoes the key back in its error body.
    let server = MockServer::start(ServerSpec::gemini(GEMINI_KEY), |r| {
        let echoed = r.headers.get("x-goog-api-key").cloned().unwrap_or_default();
        MockReply::status(403, &format!("API key {echoed} is not allowed"))
    });
    let (outcomes, report) =
        gemini_runner(&server, RunOptions::default()).run_collect(vec![synthetic_chunk(0, 1, 32, 32)]);
    let failure = outcomes[0].result.as_ref().unwrap_err();
    assert!(failure.reason.contains("HTTP 403"));
    assert!(!failure.reason.contains(GEMINI_KEY), "{}", failure.reason);
    assert!(failure.reason.contains("***"));
    let report_json = serde_json::to_string(&report).unwrap();
    assert!(!report_json.contains(GEMINI_KEY));

    let server = MockServer::start(ServerSpec::openai("m", Some(OPENAI_KEY)), |r| {
        let echoed = r.headers.get("authorization").cloned().unwrap_or_default();
        MockReply::status(401, &format!("bad {echoed}"))
    });
    let cfg = resolve("openai", &server.base_url, Some("m"), &[("OPENAI_API_KEY", OPENAI_KEY)], |_| {});
    let (outcomes, _) = runner(&cfg, RunOptions::default()).run_collect(vec![synthetic_chunk(0, 1, 32, 32)]);
    let reason = &outcomes[0].result.as_ref().unwrap_err().reason;
    assert!(!reason.contains(OPENAI_KEY), "{reason}");
    assert!(!format!("{cfg:?}").contains(OPENAI_KEY));
}

#[test]
fn provider_block_reasons_refusals_and_cut_bodies_that_echo_the_key_are_redacted() {
    // Issue 22, item 15: Gemini's `promptFeedback.blockReason` and `finishReason`, and an OpenAI
    // `refusal`, that echo the key landed in full in reports, checkpoints and logs; an error body is
    // cut to 500 characters, and a key across the cut leaked its first characters.
    let server = MockServer::start(ServerSpec::gemini(GEMINI_KEY), |r| {
        let echoed = r.headers.get("x-goog-api-key").cloned().unwrap_or_default();
        let body = match r.seq {
            0 => serde_json::json!({"promptFeedback": {"blockReason": format!("blocked for {echoed}")}}),
            _ => {
                serde_json::json!({"candidates": [{"content": {"parts": [{"text": " "}]}, "finishReason": format!("KEY {echoed}")}]})
            }
        };
        MockReply { status: 200, headers: Vec::new(), body: body.to_string(), delay: Duration::ZERO }
    });
    let (outcomes, report) = gemini_runner(&server, RunOptions::default())
        .run_collect(vec![synthetic_chunk(0, 1, 32, 32), synthetic_chunk(1, 1, 32, 32)]);
    let prefix = &GEMINI_KEY[..10];
    for o in &outcomes {
        let reason = &o.result.as_ref().unwrap_err().reason;
        assert!(!reason.contains(prefix) && reason.contains("***"), "{reason}");
    }
    let report_json = serde_json::to_string(&report).unwrap();
    assert!(!report_json.contains(prefix), "{report_json}");

    let server = MockServer::start(ServerSpec::openai("m", Some(OPENAI_KEY)), |r| {
        let echoed = r.headers.get("authorization").cloned().unwrap_or_default();
        if r.seq == 0 {
            let body = serde_json::json!({"choices": [{"index": 0, "message": {"role": "assistant", "content": null, "refusal": format!("not with {echoed}")}, "finish_reason": "stop"}]});
            MockReply { status: 200, headers: Vec::new(), body: body.to_string(), delay: Duration::ZERO }
        } else {
            // The key straddles the 500th character of the body the error keeps.
            let pad = "x".repeat(480);
            MockReply {
                status: 401,
                headers: Vec::new(),
                body: format!("{pad}{echoed} and more"),
                delay: Duration::ZERO,
            }
        }
    });
    let cfg = resolve("openai", &server.base_url, Some("m"), &[("OPENAI_API_KEY", OPENAI_KEY)], |_| {});
    let (outcomes, report) = runner(&cfg, RunOptions::default())
        .run_collect(vec![synthetic_chunk(0, 1, 32, 32), synthetic_chunk(1, 1, 32, 32)]);
    let prefix = &OPENAI_KEY[..8];
    for o in &outcomes {
        let reason = &o.result.as_ref().unwrap_err().reason;
        assert!(!reason.contains(prefix), "{reason}");
    }
    assert!(!serde_json::to_string(&report).unwrap().contains(prefix));
}

#[test]
fn openai_with_key_sends_bearer_and_json_schema() {
    let server = MockServer::start(ServerSpec::openai("gpt-4o-mini", Some(OPENAI_KEY)), |r| {
        MockReply::ok(Api::OpenAi, &answer(r.frame_names.len(), "oa"))
    });
    let cfg =
        resolve("openai", &server.base_url, Some("gpt-4o-mini"), &[("OPENAI_API_KEY", OPENAI_KEY)], |_| {});
    let (outcomes, report) =
        runner(&cfg, RunOptions::default()).run_collect(vec![synthetic_chunk(0, 2, 64, 48)]);
    server.assert_no_violations();
    assert_eq!(outcomes[0].result.as_ref().unwrap().objects.len(), 2);
    let body = &server.requests()[0].body;
    assert_eq!(body["response_format"]["json_schema"]["strict"], true);
    assert_eq!(body["max_tokens"], 8192);
    assert_eq!(report.totals.input_tokens, 900);
    assert_eq!(report.totals.output_tokens, 150);
}

#[test]
fn openai_without_key_sends_no_authorization_and_qwen25_boxes_are_absolute() {
    // Qwen2.5-VL on a local server: boxes in pixels of the smart-resized image.
    // 64x48 -> round(64/28)=2, round(48/28)=2 patches -> 56x56 (>= min_pixels 3136).
    let model = "Qwen/Qwen2.5-VL-7B-Instruct";
    let server = MockServer::start(ServerSpec::openai(model, None), |_| {
        MockReply::ok(
            Api::OpenAi,
            r#"{"room_type":"office","objects":[{"id":1,"label":"monitor","description":"d","category":"electronics","room_type":"office","boxes":[{"frame":0,"box_2d":[14,28,42,56]}]}],"relations":[]}"#,
        )
    });
    let cfg = resolve("openai", &server.base_url, Some(model), &[], |_| {});
    let (outcomes, _) = runner(&cfg, RunOptions::default()).run_collect(vec![synthetic_chunk(0, 1, 64, 48)]);
    server.assert_no_violations();
    let req = &server.requests()[0];
    assert!(!req.headers.contains_key("authorization"));
    assert!(req.text.contains("absolute pixel coordinates") && req.text.contains("56x56"), "{}", req.text);
    let b = outcomes[0].result.as_ref().unwrap().objects[0].views[0].box_px;
    assert!((b.x_min - 16.0).abs() < 1e-9, "{b:?}");
    assert!((b.y_min - 24.0).abs() < 1e-9, "{b:?}");
    assert!((b.x_max - 48.0).abs() < 1e-9, "{b:?}");
    assert!((b.y_max - 48.0).abs() < 1e-9, "{b:?}");
}

#[test]
fn openai_validation_retry_uses_assistant_and_user_turns() {
    let calls = AtomicUsize::new(0);
    let server = MockServer::start(ServerSpec::openai("m", None), move |r| {
        if calls.fetch_add(1, Ordering::SeqCst) == 0 {
            MockReply::ok(Api::OpenAi, "I see a kitchen with a chair.")
        } else {
            let msgs = r.body["messages"].as_array().unwrap();
            assert_eq!(msgs.len(), 3);
            assert_eq!(msgs[1]["role"], "assistant");
            assert!(msgs[2]["content"].as_str().unwrap().contains("not JSON"));
            MockReply::ok(Api::OpenAi, &answer(r.frame_names.len(), "retry"))
        }
    });
    let cfg = resolve("openai", &server.base_url, Some("m"), &[], |_| {});
    let (outcomes, _) = runner(&cfg, RunOptions::default()).run_collect(vec![synthetic_chunk(0, 1, 32, 32)]);
    assert_eq!(outcomes[0].result.as_ref().unwrap().objects[0].label, "chair retry");
    assert_eq!(server.num_requests(), 2);
}

#[test]
fn large_frames_are_downscaled_to_the_long_side_limit() {
    let server = MockServer::start(ServerSpec::gemini(GEMINI_KEY), |r| {
        MockReply::ok(Api::Gemini, &answer(r.frame_names.len(), "big"))
    });
    let opts = RunOptions {
        image: zing3d_vlm::ImageEncodeConfig { max_long_side_px: 100, ..Default::default() },
        ..RunOptions::default()
    };
    let (outcomes, _) = gemini_runner(&server, opts).run_collect(vec![synthetic_chunk(0, 1, 400, 300)]);
    server.assert_no_violations();
    use base64::Engine as _;
    let data = server.requests()[0].body["contents"][0]["parts"][1]["inline_data"]["data"]
        .as_str()
        .unwrap()
        .to_owned();
    let jpeg = base64::engine::general_purpose::STANDARD.decode(data).unwrap();
    let img = image::load_from_memory(&jpeg).unwrap();
    assert_eq!((img.width(), img.height()), (100, 75));
    // Boxes still map to the original 400x300 frame.
    let b = outcomes[0].result.as_ref().unwrap().objects[0].views[0].box_px;
    assert!((b.x_max - 200.0).abs() < 1e-9 && (b.y_max - 120.0).abs() < 1e-9, "{b:?}");
}

#[test]
fn gemini_masks_are_requested_decoded_and_pasted() {
    use base64::Engine as _;
    // A 4x4 box-area probability map, left half on.
    let mut map = image::GrayImage::new(4, 4);
    for y in 0..4 {
        for x in 0..2 {
            map.put_pixel(x, y, image::Luma([255]));
        }
    }
    let mut png = Vec::new();
    image::DynamicImage::ImageLuma8(map)
        .write_to(&mut std::io::Cursor::new(&mut png), image::ImageFormat::Png)
        .unwrap();
    let mask = format!("data:image/png;base64,{}", base64::engine::general_purpose::STANDARD.encode(png));
    let text = format!(
        r#"{{"room_type": "kitchen", "objects": [{{"id": 1, "label": "mug", "description": "d", "category": "tableware", "room_type": "kitchen", "boxes": [{{"frame": 0, "box_2d": [0, 0, 500, 500], "mask": "{mask}"}}]}}], "relations": []}}"#
    );
    let server =
        MockServer::start(ServerSpec::gemini(GEMINI_KEY), move |_| MockReply::ok(Api::Gemini, &text));
    let cfg =
        resolve("gemini", &server.base_url, None, &[("GEMINI_API_KEY", GEMINI_KEY)], |c| c.masks = true);
    let (outcomes, _) = runner(&cfg, RunOptions::default()).run_collect(vec![synthetic_chunk(0, 1, 64, 48)]);
    server.assert_no_violations();
    let req = &server.requests()[0];
    assert!(req.text.contains("segmentation mask"));
    let schema = &req.body["generationConfig"]["responseJsonSchema"];
    assert_eq!(
        schema["properties"]["objects"]["items"]["properties"]["boxes"]["items"]["properties"]["mask"]["type"],
        "string"
    );
    let view = &outcomes[0].result.as_ref().unwrap().objects[0].views[0];
    let m = view.mask.as_ref().unwrap();
    // Box 32x24 px at the origin, the mask kept at its size; its left half (16 px wide) is set.
    assert_eq!(m.dimensions(), (32, 24));
    assert!(view.mask_at(4, 10) > zing3d_vlm::MASK_THRESHOLD);
    assert!(view.mask_at(28, 10) <= zing3d_vlm::MASK_THRESHOLD);
    assert_eq!(view.mask_at(40, 10), 0);
    let area = zing3d_vlm::mask_area_px(m);
    assert!((14 * 24..=18 * 24).contains(&area), "{area}");
}

#[test]
fn a_text_call_sends_the_prompt_without_images_to_either_api() {
    // Task-pruning queries are text only: one user turn with the prompt, no image parts, and the
    // pruning schema as structured output (item 21 of the second hardening round: without it the
    // strict servers refused the call, so a VLM could never choose the goal).
    let schema = zing3d_vlm::prune_response_schema();
    let schema = Some(&schema);
    let prompt = "Task: go near the sofa\n0 | sofa | living room | 1.00, 2.00, 0.40 | grey";
    let answer_text = r#"{"goal_object": 0, "relevant": []}"#;
    let server =
        MockServer::start(ServerSpec::gemini(GEMINI_KEY), |_| MockReply::ok(Api::Gemini, answer_text));
    let cfg = resolve("gemini", &server.base_url, None, &[("GEMINI_API_KEY", GEMINI_KEY)], |_| {});
    let backend = zing3d_vlm::build_backend(&cfg).unwrap();
    let (reply, _ms) = zing3d_vlm::call_text(backend.as_ref(), prompt, schema).unwrap();
    server.assert_no_violations();
    assert_eq!(reply.text, answer_text);
    assert_eq!(reply.tokens.input_tokens, 1000);
    let req = &server.requests()[0];
    assert!(req.text.contains("go near the sofa") && req.frame_names.is_empty());
    assert!(!req.body.to_string().contains("inlineData"), "no image parts: {}", req.body);
    let gc = &req.body["generationConfig"];
    assert_eq!(gc["responseMimeType"], "application/json", "{}", req.body);
    assert_eq!(gc["responseJsonSchema"]["required"][0], "goal_object", "{}", req.body);

    let server = MockServer::start(ServerSpec::openai("qwen2.5-vl", Some(OPENAI_KEY)), |_| {
        MockReply::ok(Api::OpenAi, answer_text)
    });
    let cfg =
        resolve("openai", &server.base_url, Some("qwen2.5-vl"), &[("OPENAI_API_KEY", OPENAI_KEY)], |_| {});
    let backend = zing3d_vlm::build_backend(&cfg).unwrap();
    let (reply, _ms) = zing3d_vlm::call_text(backend.as_ref(), prompt, schema).unwrap();
    server.assert_no_violations();
    assert_eq!((reply.text.as_str(), reply.tokens.input_tokens), (answer_text, 900));
    assert!(!server.requests()[0].body.to_string().contains("image_url"), "no image parts");
    let rf = &server.requests()[0].body["response_format"];
    assert_eq!(
        (rf["type"].as_str(), rf["json_schema"]["name"].as_str()),
        (Some("json_schema"), Some("task_prune"))
    );
    assert_eq!(rf["json_schema"]["schema"]["properties"]["goal_object"]["type"], "integer");
    // A server error surfaces as an error (the query falls back to its ranker on it).
    let server = MockServer::start(ServerSpec::openai("qwen2.5-vl", Some(OPENAI_KEY)), |_| {
        MockReply::status(400, r#"{"error": {"message": "bad request"}}"#)
    });
    let cfg =
        resolve("openai", &server.base_url, Some("qwen2.5-vl"), &[("OPENAI_API_KEY", OPENAI_KEY)], |_| {});
    let backend = zing3d_vlm::build_backend(&cfg).unwrap();
    assert!(zing3d_vlm::call_text(backend.as_ref(), prompt, schema).is_err());
}

/// The retry waits the transport decided on, read from its `"transient failure; retrying"` warnings
/// (their `wait_ms` field) by a process-wide tracing subscriber: a record of the schedule that does not
/// depend on how fast the machine runs.
mod waits {
    use std::sync::{Mutex, Once};

    use tracing::field::{Field, Visit};
    use tracing::span::{Attributes, Id, Record};
    use tracing::{Event, Metadata, Subscriber};

    /// `(error text, wait in ms)` of every retry warning seen, across the tests of this binary.
    static WAITS: Mutex<Vec<(String, u64)>> = Mutex::new(Vec::new());

    struct RetryWarnings;

    #[derive(Default)]
    struct Fields {
        error: String,
        wait_ms: Option<u64>,
    }

    impl Visit for Fields {
        fn record_debug(&mut self, field: &Field, value: &dyn std::fmt::Debug) {
            match field.name() {
                "error" => self.error = format!("{value:?}"),
                "wait_ms" => self.wait_ms = format!("{value:?}").parse().ok(),
                _ => {}
            }
        }
    }

    impl Subscriber for RetryWarnings {
        fn enabled(&self, metadata: &Metadata<'_>) -> bool {
            metadata.is_event() && metadata.fields().field("wait_ms").is_some()
        }
        fn new_span(&self, _: &Attributes<'_>) -> Id {
            Id::from_u64(1)
        }
        fn record(&self, _: &Id, _: &Record<'_>) {}
        fn record_follows_from(&self, _: &Id, _: &Id) {}
        fn event(&self, event: &Event<'_>) {
            let mut fields = Fields::default();
            event.record(&mut fields);
            if let Some(ms) = fields.wait_ms {
                WAITS.lock().unwrap().push((fields.error, ms));
            }
        }
        fn enter(&self, _: &Id) {}
        fn exit(&self, _: &Id) {}
    }

    /// Installs the recorder (once per process); call it before the run whose waits are wanted.
    pub fn record() {
        static INSTALL: Once = Once::new();
        INSTALL.call_once(|| {
            tracing::subscriber::set_global_default(RetryWarnings)
                .expect("no other global tracing subscriber in the vlm tests");
        });
    }

    /// The waits, in ms and in order, of the retries whose error text contains `marker` (a string only
    /// one test's server sends).
    pub fn retry_waits_ms(marker: &str) -> Vec<u64> {
        WAITS.lock().unwrap().iter().filter(|(e, _)| e.contains(marker)).map(|&(_, ms)| ms).collect()
    }
}
