//! A small HTTP client for the tests: JSON calls, multipart frames, an SSE reader.

use std::time::Duration;

use serde_json::{Value, json};
use zing3d_datasets::Frame;

pub struct Client {
    pub base: String,
    pub http: reqwest::Client,
    pub token: Option<String>,
}

pub fn init_tls() {
    zing3d_vlm::install_crypto_provider();
}

impl Client {
    pub fn new(addr: std::net::SocketAddr, token: Option<&str>) -> Self {
        init_tls();
        Self { base: format!("http://{addr}"), http: reqwest::Client::new(), token: token.map(str::to_owned) }
    }

    fn auth(&self, r: reqwest::RequestBuilder) -> reqwest::RequestBuilder {
        match &self.token {
            Some(t) => r.bearer_auth(t),
            None => r,
        }
    }

    pub async fn get(&self, path: &str) -> (u16, Value) {
        let r = self.auth(self.http.get(format!("{}{path}", self.base))).send().await.unwrap();
        let status = r.status().as_u16();
        (status, r.json().await.unwrap_or(Value::Null))
    }

    pub async fn post_json(&self, path: &str, body: &Value) -> (u16, Value) {
        let r = self
            .auth(self.http.post(format!("{}{path}", self.base)))
            .header("content-type", "application/json")
            .body(body.to_string())
            .send()
            .await
            .unwrap();
        let status = r.status().as_u16();
        (status, r.json().await.unwrap_or(Value::Null))
    }

    pub async fn post_multipart(&self, path: &str, body: Vec<u8>, boundary: &str) -> (u16, Value) {
        let r = self
            .auth(self.http.post(format!("{}{path}", self.base)))
            .header("content-type", format!("multipart/form-data; boundary={boundary}"))
            .body(body)
            .send()
            .await
            .unwrap_or_else(|e| panic!("POST {path}: {e}"));
        let status = r.status().as_u16();
        (status, r.json().await.unwrap_or(Value::Null))
    }

    /// Creates a session for frames of `frame`'s camera.
    pub async fn frames_session(&self, frame: &Frame, up: [f64; 3], chunk: usize, stride: usize) -> String {
        let k = &frame.intrinsics;
        let (status, v) = self
            .post_json(
                "/api/v1/sessions",
                &json!({
                    "name": "test",
                    "intrinsics": {"width": k.width, "height": k.height, "fx": k.fx, "fy": k.fy, "cx": k.cx, "cy": k.cy},
                    "chunk_size": chunk,
                    "stride": stride,
                    "world_up": up,
                }),
            )
            .await;
        assert_eq!(status, 201, "{v}");
        v["id"].as_str().unwrap().to_owned()
    }

    pub async fn post_frame(&self, id: &str, frame: &Frame, seq: Option<u64>) -> (u16, Value) {
        let (body, boundary) = frame_body(frame, seq);
        self.post_multipart(&format!("/api/v1/sessions/{id}/frames"), body, &boundary).await
    }

    /// Waits until the session is in `state` (or gives up after `secs`).
    pub async fn wait_state(&self, id: &str, state: &str, secs: u64) -> Value {
        let deadline = std::time::Instant::now() + Duration::from_secs(secs);
        loop {
            let (_, v) = self.get(&format!("/api/v1/sessions/{id}")).await;
            if v["state"] == state {
                return v;
            }
            assert!(std::time::Instant::now() < deadline, "session {id} never reached {state}: {v}");
            tokio::time::sleep(Duration::from_millis(50)).await;
        }
    }
}

/// One multipart part.
pub fn part(out: &mut Vec<u8>, boundary: &str, name: &str, file: Option<(&str, &str)>, bytes: &[u8]) {
    out.extend_from_slice(format!("--{boundary}\r\n").as_bytes());
    match file {
        Some((file_name, content_type)) => out.extend_from_slice(
            format!("Content-Disposition: form-data; name=\"{name}\"; filename=\"{file_name}\"\r\nContent-Type: {content_type}\r\n\r\n")
                .as_bytes(),
        ),
        None => out.extend_from_slice(format!("Content-Disposition: form-data; name=\"{name}\"\r\n\r\n").as_bytes()),
    }
    out.extend_from_slice(bytes);
    out.extend_from_slice(b"\r\n");
}

pub fn end(out: &mut Vec<u8>, boundary: &str) {
    out.extend_from_slice(format!("--{boundary}--\r\n").as_bytes());
}

pub fn png_of(frame: &Frame) -> Vec<u8> {
    let mut color = Vec::new();
    image::DynamicImage::ImageRgb8(frame.color.clone())
        .write_to(&mut std::io::Cursor::new(&mut color), image::ImageFormat::Png)
        .unwrap();
    color
}

pub fn f32_of(frame: &Frame) -> Vec<u8> {
    let d = &frame.depth;
    let mut out = Vec::with_capacity((d.width() * d.height() * 4) as usize);
    for v in 0..d.height() {
        for u in 0..d.width() {
            out.extend_from_slice(&d.get(u, v).unwrap_or(0.0).to_le_bytes());
        }
    }
    out
}

pub fn pose_of(frame: &Frame) -> String {
    let m = frame.world_from_camera.to_homogeneous();
    let rows: Vec<Vec<f64>> = (0..4).map(|r| (0..4).map(|c| m[(r, c)]).collect()).collect();
    serde_json::to_string(&rows).unwrap()
}

/// A frame as the service takes it: lossless PNG colour, float32 metres, the pose, the name.
pub fn frame_body(frame: &Frame, seq: Option<u64>) -> (Vec<u8>, String) {
    let boundary = "zing3d-test-boundary-7d1c".to_string();
    let mut body = Vec::new();
    part(&mut body, &boundary, "color", Some(("c.png", "image/png")), &png_of(frame));
    part(&mut body, &boundary, "depth", Some(("d.f32", "application/octet-stream")), &f32_of(frame));
    part(&mut body, &boundary, "pose", None, pose_of(frame).as_bytes());
    part(&mut body, &boundary, "name", None, frame.name.as_bytes());
    if let Some(t) = frame.timestamp_s {
        part(&mut body, &boundary, "timestamp", None, t.to_string().as_bytes());
    }
    if let Some(s) = seq {
        part(&mut body, &boundary, "seq", None, s.to_string().as_bytes());
    }
    end(&mut body, &boundary);
    (body, boundary)
}

/// One Server-Sent Event.
#[derive(Debug, Clone)]
pub struct Sse {
    pub event: String,
    pub id: Option<String>,
    pub data: String,
}

/// Reads events from `url` until `stop` says so or `secs` pass.
pub async fn read_events(client: &Client, url: &str, secs: u64, stop: impl Fn(&[Sse]) -> bool) -> Vec<Sse> {
    let mut r = client.auth(client.http.get(format!("{}{url}", client.base))).send().await.unwrap();
    assert_eq!(r.status().as_u16(), 200);
    assert!(r.headers()["content-type"].to_str().unwrap().starts_with("text/event-stream"));
    let deadline = tokio::time::Instant::now() + Duration::from_secs(secs);
    let mut buf = String::new();
    let mut events = Vec::new();
    while !stop(&events) {
        let chunk = tokio::time::timeout_at(deadline, r.chunk()).await;
        let Ok(Ok(Some(bytes))) = chunk else { break };
        buf.push_str(&String::from_utf8_lossy(&bytes));
        while let Some(end) = buf.find("\n\n") {
            let block: String = buf.drain(..end + 2).collect();
            let mut e = Sse { event: "message".into(), id: None, data: String::new() };
            let mut any = false;
            for line in block.lines() {
                if let Some(v) = line.strip_prefix("event:") {
                    e.event = v.trim().into();
                    any = true;
                } else if let Some(v) = line.strip_prefix("id:") {
                    e.id = Some(v.trim().into());
                } else if let Some(v) = line.strip_prefix("data:") {
                    e.data.push_str(v.strip_prefix(' ').unwrap_or(v));
                    any = true;
                }
            }
            if any {
                events.push(e);
            }
        }
    }
    events
}
