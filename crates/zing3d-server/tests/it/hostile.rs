//! Hostile and malformed requests: only 4xx answers, the server stays up, its memory stays flat; auth,
//! rate limit, CORS and bind rules.

use std::io::{Read, Write};

use serde_json::{Value, json};

use crate::client::{Client, end, part};
use crate::{config, living_room, start};

/// A multipart field: name, file name and content type, bytes.
type Field<'a> = (&'a str, Option<(&'a str, &'a str)>, Vec<u8>);

const TOKEN: &str = "test-token-0123456789abcdef";

fn rss_kb() -> u64 {
    std::fs::read_to_string("/proc/self/status")
        .unwrap()
        .lines()
        .find_map(|l| {
            l.strip_prefix("VmRSS:").map(|v| v.trim().trim_end_matches(" kB").trim().parse().unwrap())
        })
        .unwrap()
}

/// A raw request over TCP; the status of the answer (0 when the server closed without one).
fn raw(addr: std::net::SocketAddr, request: &[u8]) -> u16 {
    let mut s = std::net::TcpStream::connect(addr).unwrap();
    s.set_read_timeout(Some(std::time::Duration::from_secs(10))).unwrap();
    let _ = s.write_all(request);
    let mut buf = Vec::new();
    let _ = s.read_to_end(&mut buf);
    let text = String::from_utf8_lossy(&buf);
    text.split_whitespace().nth(1).and_then(|c| c.parse().ok()).unwrap_or(0)
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_thousand_hostile_requests_get_only_4xx_and_the_server_stays_up_with_flat_memory() {
    let _serial = crate::serial().await;
    let tmp = tempfile::tempdir().unwrap();
    let mut c = config(&tmp.path().join("store"));
    c.token = Some(TOKEN.into());
    c.limits.max_frame_bytes = 4 << 20;
    c.limits.rate_per_s = 1e6;
    c.limits.rate_burst = 1e6;
    let server = start(c).await;
    let good = Client::new(server.addr, Some(TOKEN));
    let anon = Client::new(server.addr, None);
    let wrong = Client::new(server.addr, Some("not-the-token-at-all-xx"));
    let d = zing3d_datasets::open(
        &living_room(),
        &zing3d_datasets::ReadOptions { max_frames: Some(1), ..Default::default() },
    )
    .unwrap();
    let f = d.load(0).unwrap();
    let up = d.world_up().up();
    let id = good.frames_session(&f, [up.x, up.y, up.z], 10, 1).await;
    let k = json!({"width": 640, "height": 480, "fx": 525.0, "fy": 525.0, "cx": 319.5, "cy": 239.5});

    let color = crate::client::png_of(&f);
    let depth = crate::client::f32_of(&f);
    let frame = |fields: &[Field<'_>]| {
        let b = "hostile-b";
        let mut body = Vec::new();
        for (name, file, bytes) in fields {
            part(&mut body, b, name, *file, bytes);
        }
        end(&mut body, b);
        body
    };
    let pose = crate::client::pose_of(&f).into_bytes();
    let png = Some(("c.png", "image/png"));
    let raw32 = Some(("d.f32", "application/octet-stream"));
    let small = {
        let mut out = Vec::new();
        image::DynamicImage::ImageRgb8(image::RgbImage::new(64, 48))
            .write_to(&mut std::io::Cursor::new(&mut out), image::ImageFormat::Png)
            .unwrap();
        out
    };
    let huge_json = format!("{{\"name\": \"{}\"}}", "x".repeat(2 << 20));

    let mut statuses = std::collections::BTreeMap::<u16, usize>::new();
    let mut rss_after_warmup = 0;
    let fp = format!("/api/v1/sessions/{id}/frames");
    for i in 0..1000usize {
        if i == 100 {
            rss_after_warmup = rss_kb();
        }
        let status = match i % 25 {
            0 => good.post_json("/api/v1/sessions", &json!("{")).await.0,
            1 => good.post_json("/api/v1/sessions", &json!({"intrinsics": k, "chunk_size": "ten"})).await.0,
            2 => good.post_json("/api/v1/sessions", &json!({"intrinsics": k, "colour": 1})).await.0,
            // A 2 MiB JSON body, over the 1 MiB limit: refused from its Content-Length.
            3 => raw(server.addr, format!("POST /api/v1/sessions HTTP/1.1\r\nHost: x\r\nAuthorization: Bearer {TOKEN}\r\nContent-Type: application/json\r\nContent-Length: {}\r\nConnection: close\r\n\r\n{}", huge_json.len(), &huge_json[..1000]).as_bytes()),
            4 => anon.get("/api/v1/sessions").await.0,
            5 => wrong.get(&format!("/api/v1/sessions/{id}/graph")).await.0,
            6 => good.get("/api/v1/sessions/s0000000000000000/graph").await.0,
            7 => good.get("/api/v1/sessions/..%2F..%2Fetc%2Fpasswd/graph").await.0,
            8 => raw(server.addr, format!("GET /api/v1/sessions/../../etc/passwd HTTP/1.1\r\nHost: x\r\nAuthorization: Bearer {TOKEN}\r\nConnection: close\r\n\r\n").as_bytes()),
            9 => good.post_multipart(&fp, frame(&[("color", png, color.clone())]), "hostile-b").await.0,
            10 => good.post_multipart(&fp, frame(&[("color", png, color.clone()), ("depth", raw32, depth.clone()), ("pose", None, b"[[NaN]]".to_vec())]), "hostile-b").await.0,
            11 => good.post_multipart(&fp, frame(&[("color", png, small.clone()), ("depth", raw32, depth.clone()), ("pose", None, pose.clone())]), "hostile-b").await.0,
            12 => good.post_multipart(&fp, frame(&[("color", png, b"not an image".to_vec()), ("depth", raw32, depth.clone()), ("pose", None, pose.clone())]), "hostile-b").await.0,
            13 => good.post_multipart(&fp, frame(&[("color", png, color.clone()), ("depth", raw32, depth[..1000].to_vec()), ("pose", None, pose.clone())]), "hostile-b").await.0,
            // Over the 4 MiB frame limit: refused from its Content-Length, before the body is read.
            14 => raw(server.addr, format!("POST {fp} HTTP/1.1\r\nHost: x\r\nAuthorization: Bearer {TOKEN}\r\nContent-Type: multipart/form-data; boundary=b\r\nContent-Length: {}\r\nConnection: close\r\n\r\n", 5 << 20).as_bytes()),
            15 => good.post_json(&fp, &json!({"color": "x"})).await.0,
            16 => good.post_multipart(&fp, frame(&[("colour", None, b"x".to_vec())]), "hostile-b").await.0,
            17 => good.post_json(&format!("/api/v1/sessions/{id}/query"), &json!({"query": ""})).await.0,
            18 => good.post_json(&format!("/api/v1/sessions/{id}/query"), &json!({"query": "sofa", "pose": [1, 2]})).await.0,
            19 => good.get(&format!("/api/v1/sessions/{id}/changes?since=abc")).await.0,
            20 => good.get(&format!("/api/v1/sessions/{id}/export/..%2Fgraph")).await.0,
            21 => good.http.delete(format!("{}/api/v1/sessions", good.base)).bearer_auth(TOKEN).send().await.unwrap().status().as_u16(),
            22 => good.post_json("/api/v1/sessions", &json!({"dataset": "icl_livingroom1"})).await.0,
            23 => good.post_json("/api/v1/sessions", &json!({"intrinsics": {"width": 0, "height": 480, "hfov_deg": 90.0}})).await.0,
            _ => raw(server.addr, b"\x16\x03\x01\x02\x00garbage that is not HTTP\r\n\r\n"),
        };
        *statuses.entry(status).or_default() += 1;
        assert!((400..500).contains(&status), "request {i} (kind {}) got {status}", i % 25);
    }
    let growth_kb = rss_kb().saturating_sub(rss_after_warmup);
    assert!(growth_kb < 64 * 1024, "memory grew {growth_kb} kB over 900 hostile requests");
    // Still up, and still taking good frames.
    let (status, _) = anon.get("/healthz").await;
    assert_eq!(status, 200);
    let (status, v) = good.post_frame(&id, &f, None).await;
    assert_eq!(status, 200, "{v}");
    assert_eq!(v["seq"], 0, "no hostile frame was stored");
    // Errors are JSON with a status, a code and a message, and never echo the token.
    let (status, v) = wrong.get("/api/v1/sessions").await;
    assert_eq!(status, 401);
    assert_eq!(v["error"]["status"], 401);
    assert!(!v.to_string().contains("not-the-token"));
    let r = good.http.get(format!("{}/metrics", good.base)).bearer_auth(TOKEN).send().await.unwrap();
    let text = r.text().await.unwrap();
    assert!(text.contains("zing3d_frames_rejected_total"), "{text}");
    eprintln!("statuses: {statuses:?}, memory growth {growth_kb} kB");
    server.stop().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn the_rate_limit_answers_429_with_retry_after_and_healthz_is_exempt() {
    let _serial = crate::serial().await;
    let tmp = tempfile::tempdir().unwrap();
    let mut c = config(&tmp.path().join("store"));
    c.limits.rate_per_s = 1.0;
    c.limits.rate_burst = 5.0;
    let server = start(c).await;
    let client = Client::new(server.addr, None);
    let mut codes = Vec::new();
    for _ in 0..8 {
        codes.push(client.get("/api/v1/sessions").await.0);
    }
    assert_eq!(&codes[..5], &[200; 5]);
    assert!(codes[5..].iter().all(|c| *c == 429), "{codes:?}");
    let r = client.http.get(format!("{}/api/v1/sessions", client.base)).send().await.unwrap();
    assert!(r.headers().get("retry-after").is_some());
    assert_eq!(client.get("/healthz").await.0, 200);
    server.stop().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn binding_beyond_loopback_needs_a_token_and_cors_is_off_unless_an_origin_is_named() {
    let _serial = crate::serial().await;
    let tmp = tempfile::tempdir().unwrap();
    let mut c = config(&tmp.path().join("store"));
    c.bind = "0.0.0.0".parse().unwrap();
    let e = zing3d_server::start(c).await.unwrap_err();
    assert!(e.to_string().contains("token"), "{e}");
    let mut c = config(&tmp.path().join("store"));
    c.token = Some("short".into());
    assert!(zing3d_server::start(c).await.is_err(), "a short token is refused");

    let server = start(config(&tmp.path().join("store"))).await;
    let http = reqwest::Client::new();
    let r = http
        .get(format!("http://{}/api/v1/sessions", server.addr))
        .header("origin", "http://evil.example")
        .send()
        .await
        .unwrap();
    assert!(r.headers().get("access-control-allow-origin").is_none());
    let r = http
        .request(reqwest::Method::OPTIONS, format!("http://{}/api/v1/sessions", server.addr))
        .header("origin", "http://evil.example")
        .send()
        .await
        .unwrap();
    assert_eq!(r.status().as_u16(), 403);
    server.stop().await;

    let mut c = config(&tmp.path().join("store2"));
    c.cors_origin = Some("http://planner.local:3000".into());
    let server = start(c).await;
    let r = http
        .request(reqwest::Method::OPTIONS, format!("http://{}/api/v1/sessions", server.addr))
        .header("origin", "http://planner.local:3000")
        .send()
        .await
        .unwrap();
    assert_eq!(r.status().as_u16(), 204);
    assert_eq!(r.headers()["access-control-allow-origin"], "http://planner.local:3000");
    let r = http
        .get(format!("http://{}/api/v1/sessions", server.addr))
        .header("origin", "http://evil.example")
        .send()
        .await
        .unwrap();
    assert!(r.headers().get("access-control-allow-origin").is_none());
    server.stop().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_graph_is_served_read_only_with_its_exports_and_events_accept_the_token_in_the_query() {
    let _serial = crate::serial().await;
    let tmp = tempfile::tempdir().unwrap();
    let graph = crate::built_graph();
    let mut c = config(&tmp.path().join("unused"));
    c.graph = Some(crate::built_dir().join("graph.json"));
    c.token = Some(TOKEN.into());
    let server = start(c).await;
    let client = Client::new(server.addr, Some(TOKEN));
    let (_, v) = client.get("/api/v1/sessions").await;
    assert_eq!(v["sessions"][0]["id"], "graph");
    assert_eq!(v["sessions"][0]["state"], "read-only");
    let (_, v) = client.get("/api/v1/sessions/graph/graph").await;
    assert_eq!(v["graph"]["objects"].as_array().unwrap().len(), graph.num_objects());
    let (status, v) = client
        .post_json("/api/v1/sessions", &json!({"intrinsics": {"width": 4, "height": 4, "hfov_deg": 90.0}}))
        .await;
    assert_eq!(status, 409, "{v}");
    let (status, _) = client.post_json("/api/v1/sessions/graph/finish", &Value::Null).await;
    assert_eq!(status, 409);
    let label = graph.objects().next().map(|(_, o)| o.label().to_string()).unwrap();
    let (status, v) =
        client.post_json("/api/v1/sessions/graph/query", &json!({"query": format!("the {label}")})).await;
    assert_eq!(status, 200, "{v}");
    let (status, v) =
        client.post_json("/api/v1/sessions/graph/query", &json!({"query": "the sofa", "vlm": true})).await;
    assert_eq!(status, 422, "{v}");
    assert!(v["error"]["message"].as_str().unwrap().contains("replay"), "{v}");
    // EventSource cannot send headers: the token may come as access_token.
    let anon = Client::new(server.addr, None);
    let url = format!("/api/v1/sessions/graph/events?access_token={TOKEN}");
    let events = crate::client::read_events(&anon, &url, 10, |e| !e.is_empty()).await;
    assert_eq!(events[0].event, "progress");
    let page = reqwest::get(format!("http://{}/", server.addr)).await.unwrap();
    assert_eq!(page.status().as_u16(), 200, "the page itself needs no token");
    server.stop().await;
}

/// An OpenAI-compatible server that answers every chat completion with `content`.
async fn openai_mock(content: String) -> std::net::SocketAddr {
    use axum::routing::post;
    let app = axum::Router::new().route(
        "/v1/chat/completions",
        post(move || {
            let content = content.clone();
            async move {
                axum::Json(json!({
                    "id": "mock", "object": "chat.completion", "model": "mock-vl",
                    "choices": [{"index": 0, "finish_reason": "stop", "message": {"role": "assistant", "content": content}}],
                    "usage": {"prompt_tokens": 10, "completion_tokens": 5, "total_tokens": 15}
                }))
            }
        }),
    );
    let listener = tokio::net::TcpListener::bind("127.0.0.1:0").await.unwrap();
    let addr = listener.local_addr().unwrap();
    tokio::spawn(async move { axum::serve(listener, app).await });
    addr
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_query_with_vlm_true_lets_the_servers_vlm_choose_the_goal() {
    let _serial = crate::serial().await;
    let tmp = tempfile::tempdir().unwrap();
    let graph = crate::built_graph();
    // The VLM picks the last object, whatever the words of the query.
    let goal = graph.objects().last().map(|(id, _)| u64::from(id.0)).unwrap();
    let mock = openai_mock(json!({"goal_object": goal, "relevant": []}).to_string()).await;
    let vlm = zing3d_vlm::VlmConfig::default()
        .resolve(&zing3d_vlm::VlmOverrides {
            backend: Some("openai".into()),
            base_url: Some(format!("http://{mock}/v1")),
            model: Some("mock-vl".into()),
            no_cache: true,
            ..Default::default()
        })
        .unwrap();
    let mut c = config(&tmp.path().join("unused"));
    c.graph = Some(crate::built_dir().join("graph.json"));
    c.vlm = vlm;
    let server = start(c).await;
    let client = Client::new(server.addr, None);
    let (status, v) = client
        .post_json("/api/v1/sessions/graph/query", &json!({"query": "somewhere to rest", "vlm": true}))
        .await;
    assert_eq!(status, 200, "{v}");
    assert_eq!(v["goal"]["id"].as_u64(), Some(goal), "{v}");
    assert!(v.to_string().contains("openai"), "the result names the VLM that chose: {v}");
    server.stop().await;
}
