//! Reduced requests on the wire, and what they cost: image counts and sizes as the local Gemini and
//! OpenAI-compatible servers receive them, tokens as the providers report them or as estimated.

use serde_json::json;
use zing3d_vlm::{ModelPrice, RunOptions};

use crate::server::{Api, MockReply, MockServer, ServerSpec};
use crate::{answer, resolve, runner, synthetic_chunk};

const GEMINI_KEY: &str = "AIzaTEST-gemini-key-0123456789";

/// Gemini 2.x's documented rule, written out independently of the crate's.
fn gemini_image_tokens(w: u32, h: u32) -> u64 {
    if w <= 384 && h <= 384 { 258 } else { 258 * u64::from(w.div_ceil(768) * h.div_ceil(768)) }
}

/// A Gemini reply whose usage counts the request's images as the server decoded them, per modality.
fn counted_reply(r: &crate::server::Recorded) -> MockReply {
    let image: u64 = r.image_sizes.iter().map(|&(w, h)| gemini_image_tokens(w, h)).sum();
    let text = 700u64;
    let body = json!({
        "candidates": [{"content": {"role": "model", "parts": [{"text": answer(r.frame_names.len(), "ok")}]},
                        "finishReason": "STOP", "index": 0}],
        "usageMetadata": {"promptTokenCount": image + text, "candidatesTokenCount": 180,
                          "totalTokenCount": image + text + 180,
                          "promptTokensDetails": [{"modality": "TEXT", "tokenCount": text},
                                                  {"modality": "IMAGE", "tokenCount": image}]},
        "modelVersion": "gemini-2.5-flash"
    });
    MockReply { status: 200, headers: Vec::new(), body: body.to_string(), delay: std::time::Duration::ZERO }
}

#[test]
fn gemini_receives_images_at_the_side_asked_for_and_reports_their_tokens() {
    let server = MockServer::start(ServerSpec::gemini(GEMINI_KEY), counted_reply);
    let cfg = resolve("gemini", &server.base_url, None, &[("GEMINI_API_KEY", GEMINI_KEY)], |_| {});
    let mut image_tokens = Vec::new();
    for (side, sent) in [(0u32, (1280u32, 960u32)), (768, (768, 576)), (320, (320, 240))] {
        let opts = RunOptions {
            image: zing3d_vlm::ImageEncodeConfig { max_long_side_px: side, ..Default::default() },
            prices: [(
                cfg.model.clone(),
                ModelPrice { input_per_million: 0.1, output_per_million: 0.4, currency: "USD".into() },
            )]
            .into_iter()
            .collect(),
            ..RunOptions::default()
        };
        let (outcomes, report) = runner(&cfg, opts).run_collect(vec![synthetic_chunk(0, 3, 1280, 960)]);
        server.assert_no_violations();
        let req = server.requests().last().cloned().unwrap();
        assert_eq!(req.image_sizes, vec![sent; 3], "side {side}");
        // The compact prompt and its schema go with every request: the same fields, without their
        // documentation or the frame list.
        let schema = &req.body["generationConfig"]["responseJsonSchema"];
        assert_eq!(schema["type"], "object");
        assert!(schema["properties"].get("frames").is_none() && !schema.to_string().contains("One sentence"));
        assert!(schema["properties"]["objects"]["items"]["properties"]["description"].is_object());
        assert!(req.text.contains(zing3d_vlm::COMPACT_ANSWER_RULE), "{}", req.text);
        // Boxes map back to the full frame whatever the sent size.
        let b = outcomes[0].result.as_ref().unwrap().objects[0].views[0].box_px;
        assert!((b.x_max - 640.0).abs() < 1e-9, "side {side}: {b:?}");
        let t = report.totals;
        assert!(!t.tokens_estimated, "Gemini reported every count");
        assert_eq!(t.input_image_tokens, 3 * gemini_image_tokens(sent.0, sent.1));
        assert_eq!((t.input_text_tokens, t.output_tokens), (700, 180));
        let cost = report.cost.unwrap();
        let expected = (t.input_tokens as f64 * 0.1 + 180.0 * 0.4) / 1e6;
        assert!((cost.total - expected).abs() < 1e-12 && cost.currency == "USD" && !cost.estimated);
        image_tokens.push(t.input_image_tokens);
    }
    assert_eq!(image_tokens, vec![3 * 1032, 3 * 258, 3 * 258]);
}

#[test]
fn openai_compatible_usage_is_split_by_the_qwen_rule_and_marked_estimated() {
    let model = "Qwen/Qwen2.5-VL-7B-Instruct";
    let server = MockServer::start(ServerSpec::openai(model, None), |r| {
        MockReply::ok(Api::OpenAi, &answer(r.image_sizes.len(), "ok"))
    });
    let cfg = resolve("openai", &server.base_url, Some(model), &[], |_| {});
    let opts = RunOptions {
        image: zing3d_vlm::ImageEncodeConfig { max_long_side_px: 320, ..Default::default() },
        ..RunOptions::default()
    };
    let (_, report) = runner(&cfg, opts).run_collect(vec![synthetic_chunk(0, 2, 640, 480)]);
    server.assert_no_violations();
    let req = &server.requests()[0];
    assert_eq!(req.image_sizes, vec![(320, 240); 2]);
    assert!(req.body["response_format"]["json_schema"]["schema"].is_object());
    // 320 x 240 smart-resizes to 308 x 252: 11 x 9 patches, plus the two vision markers.
    let t = report.totals;
    assert_eq!(t.input_tokens, 900, "the server's total is kept");
    assert_eq!(t.input_image_tokens, 2 * (11 * 9 + 2));
    assert_eq!(t.input_text_tokens, 900 - 2 * (11 * 9 + 2));
    assert!(t.tokens_estimated);
    assert_eq!(report.image_token_rule, "qwen-patches");
    assert!(report.cost.is_none(), "no price configured, no cost");
}
