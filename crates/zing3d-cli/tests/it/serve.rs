//! `zing3d serve` as a process: killed with SIGKILL while streaming, restarted on its store, it ends with
//! the graph of an uninterrupted run.

use std::io::{BufRead, BufReader, Read, Write};
use std::net::{SocketAddr, TcpStream};
use std::path::Path;
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use serde_json::{Value, json};

/// A `zing3d serve` child, killed (SIGKILL) when dropped.
struct Server {
    child: Child,
    addr: SocketAddr,
}

impl Server {
    fn start(store: &Path, replay: &str) -> Self {
        let mut child = Command::new(env!("CARGO_BIN_EXE_zing3d"))
            .args([
                "serve",
                "--store",
                store.to_str().unwrap(),
                "--port",
                "0",
                "--vlm",
                replay,
                "--rate-limit",
                "100000",
                "--rate-burst",
                "100000",
            ])
            .stderr(Stdio::piped())
            .stdout(Stdio::null())
            .spawn()
            .unwrap();
        let stderr = child.stderr.take().unwrap();
        let (tx, rx) = std::sync::mpsc::channel();
        std::thread::spawn(move || {
            for line in BufReader::new(stderr).lines().map_while(Result::ok) {
                if let Some(rest) = line.split("http://").nth(1) {
                    let _ = tx.send(rest.split('/').next().unwrap_or_default().to_owned());
                }
            }
        });
        let addr = rx
            .recv_timeout(Duration::from_secs(60))
            .expect("zing3d serve printed no address")
            .parse()
            .unwrap();
        Self { child, addr }
    }

    /// SIGKILL: no cleanup, like a crash or a power cut of the process.
    fn kill(mut self) {
        self.child.kill().unwrap();
        self.child.wait().unwrap();
    }
}

impl Drop for Server {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

/// One HTTP/1.1 exchange; the status and the body.
fn http(addr: SocketAddr, method: &str, path: &str, content_type: &str, body: &[u8]) -> (u16, Vec<u8>) {
    let mut s = TcpStream::connect(addr).unwrap();
    s.set_read_timeout(Some(Duration::from_secs(60))).unwrap();
    let head = format!(
        "{method} {path} HTTP/1.1\r\nHost: {addr}\r\nConnection: close\r\nContent-Type: {content_type}\r\nContent-Length: {}\r\n\r\n",
        body.len()
    );
    s.write_all(head.as_bytes()).unwrap();
    s.write_all(body).unwrap();
    let mut raw = Vec::new();
    s.read_to_end(&mut raw).unwrap();
    let split = raw.windows(4).position(|w| w == b"\r\n\r\n").expect("an HTTP response");
    let status = String::from_utf8_lossy(&raw[..split]).split_whitespace().nth(1).unwrap().parse().unwrap();
    (status, raw[split + 4..].to_vec())
}

pub(crate) fn json_of(addr: SocketAddr, method: &str, path: &str, body: &Value) -> (u16, Value) {
    let (status, bytes) = http(addr, method, path, "application/json", body.to_string().as_bytes());
    (status, serde_json::from_slice(&bytes).unwrap_or(Value::Null))
}

/// A frame with its original files: JPEG colour, 16-bit PNG depth in millimetres.
fn frame_body(f: &zing3d_datasets::Frame, seq: u64) -> Vec<u8> {
    let m = f.world_from_camera.to_homogeneous();
    let pose: Vec<Vec<f64>> = (0..4).map(|r| (0..4).map(|c| m[(r, c)]).collect()).collect();
    let mut b = Vec::new();
    let mut part = |name: &str, file: Option<&str>, bytes: &[u8]| {
        let disposition = match file {
            Some(fname) => format!("form-data; name=\"{name}\"; filename=\"{fname}\""),
            None => format!("form-data; name=\"{name}\""),
        };
        b.extend_from_slice(format!("--B0undary\r\nContent-Disposition: {disposition}\r\n\r\n").as_bytes());
        b.extend_from_slice(bytes);
        b.extend_from_slice(b"\r\n");
    };
    part("color", Some("c.jpg"), &std::fs::read(&f.color_path).unwrap());
    part("depth", Some("d.png"), &std::fs::read(&f.depth_path).unwrap());
    part("pose", None, serde_json::to_string(&pose).unwrap().as_bytes());
    part("name", None, f.name.as_bytes());
    part("seq", None, seq.to_string().as_bytes());
    b.extend_from_slice(b"--B0undary--\r\n");
    b
}

pub(crate) fn wait_done(addr: SocketAddr, id: &str) -> Value {
    let deadline = Instant::now() + Duration::from_secs(180);
    loop {
        let (_, v) = json_of(addr, "GET", &format!("/api/v1/sessions/{id}"), &Value::Null);
        if v["state"] == "done" {
            return v;
        }
        assert!(Instant::now() < deadline, "the session never finished: {v}");
        std::thread::sleep(Duration::from_millis(100));
    }
}

fn canonical(text: &str) -> String {
    let mut g = zing3d_graph::SceneGraph::from_json_str(text).unwrap();
    g.building_mut().map = None;
    let floors = g.floors().iter().map(|f| zing3d_graph::FloorNode { map: None, ..f.clone() }).collect();
    let stairs = g.stairs().to_vec();
    g.set_floor_layer(floors, stairs).unwrap();
    g.to_json_string(&zing3d_graph::SaveOptions { include_clouds: true, pretty: true }).unwrap()
}

#[test]
fn a_server_killed_while_streaming_restarts_on_its_store_and_ends_with_the_graph_of_an_uninterrupted_run() {
    let dir = tempfile::tempdir().unwrap();
    let icl = super::data_dir().join("icl_livingroom1");
    let replay = format!("replay:{}", icl.join("reference_2dsg").display());
    super::ok(&super::build(&dir.path().join("build"), &[], &[]));
    let expected = canonical(&std::fs::read_to_string(dir.path().join("build/graph.json")).unwrap());

    let d = zing3d_datasets::open(&icl, &zing3d_datasets::ReadOptions { stride: 5, ..Default::default() })
        .unwrap();
    let frames: Vec<_> = (0..d.len()).map(|i| d.load(i).unwrap()).collect();
    let k = d.intrinsics();
    let up = d.world_up().up();
    let store = dir.path().join("store");
    let mut server = Server::start(&store, &replay);
    let (status, v) = json_of(
        server.addr,
        "POST",
        "/api/v1/sessions",
        &json!({
            "intrinsics": {"width": k.width, "height": k.height, "fx": k.fx, "fy": k.fy, "cx": k.cx, "cy": k.cy},
            "chunk_size": 10,
            "world_up": [up.x, up.y, up.z],
        }),
    );
    assert_eq!(status, 201, "{v}");
    let id = v["id"].as_str().unwrap().to_owned();
    // Killed after 7 frames (inside the first chunk), after 23 (two chunks in flight or being applied),
    // and right after the 38th; each restart goes on from the frames the store acknowledged.
    let mut acknowledged = 0u64;
    for kill_after in [7u64, 23, 38] {
        let (_, v) = json_of(server.addr, "GET", &format!("/api/v1/sessions/{id}"), &Value::Null);
        let next = v["next_seq"].as_u64().unwrap();
        assert!(next >= acknowledged, "the store lost acknowledged frames: {next} < {acknowledged}");
        for seq in next..kill_after {
            let (status, body) = http(
                server.addr,
                "POST",
                &format!("/api/v1/sessions/{id}/frames"),
                "multipart/form-data; boundary=B0undary",
                &frame_body(&frames[seq as usize], seq),
            );
            assert_eq!(status, 200, "{}", String::from_utf8_lossy(&body));
            acknowledged = seq + 1;
        }
        server.kill();
        server = Server::start(&store, &replay);
    }
    let (_, v) = json_of(server.addr, "GET", &format!("/api/v1/sessions/{id}"), &Value::Null);
    assert_eq!(v["next_seq"].as_u64().unwrap(), acknowledged, "every acknowledged frame survived the kills");
    for seq in acknowledged..frames.len() as u64 {
        let (status, body) = http(
            server.addr,
            "POST",
            &format!("/api/v1/sessions/{id}/frames"),
            "multipart/form-data; boundary=B0undary",
            &frame_body(&frames[seq as usize], seq),
        );
        assert_eq!(status, 200, "{}", String::from_utf8_lossy(&body));
    }
    let (status, _) = json_of(server.addr, "POST", &format!("/api/v1/sessions/{id}/finish"), &json!({}));
    assert_eq!(status, 202);
    let summary = wait_done(server.addr, &id);
    assert_eq!(
        (summary["chunks_applied"].as_u64(), summary["version"].as_u64()),
        (Some(5), Some(5)),
        "{summary}"
    );
    let (_, body) = http(
        server.addr,
        "GET",
        &format!("/api/v1/sessions/{id}/graph?clouds=true"),
        "application/json",
        b"",
    );
    let v: Value = serde_json::from_slice(&body).unwrap();
    super::assert_same_text(&expected, &canonical(&v["graph"].to_string()), "the graph after three kills");
    // A finished session comes back finished after one more restart.
    server.kill();
    let server = Server::start(&store, &replay);
    let (_, v) = json_of(server.addr, "GET", &format!("/api/v1/sessions/{id}"), &Value::Null);
    assert_eq!(v["state"], "done");
    assert_eq!(
        v["objects"].as_u64(),
        Some(zing3d_graph::SceneGraph::from_json_str(&expected).unwrap().num_objects() as u64)
    );
}

#[test]
fn serve_without_a_usable_vlm_warns_at_start_naming_the_problem() {
    // Issue 22, item 4: `serve` started with no usable VLM and failed only when a session was created.
    let tmp = tempfile::tempdir().unwrap();
    let mut child = Command::new(env!("CARGO_BIN_EXE_zing3d"))
        .args([
            "serve",
            "--store",
            tmp.path().join("store").to_str().unwrap(),
            "--port",
            "0",
            "--vlm",
            "gemini",
        ])
        .env_remove("GEMINI_API_KEY")
        .env_remove("GOOGLE_API_KEY")
        .stderr(Stdio::piped())
        .stdout(Stdio::null())
        .spawn()
        .unwrap();
    let stderr = child.stderr.take().unwrap();
    let mut before_listening = Vec::new();
    for line in BufReader::new(stderr).lines().map_while(Result::ok) {
        if line.contains("listening on") {
            break;
        }
        before_listening.push(line);
    }
    let _ = child.kill();
    let _ = child.wait();
    let text = before_listening.join("\n");
    assert!(text.contains("warning: no usable VLM") && text.contains("key"), "{text}");
}
