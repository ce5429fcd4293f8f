//! `zing3d serve` with its clients: the Python example client and the live viewer page in headless
//! Chromium.
//!
//! The Python test needs `python3` with `requests` (`pip install requests`); without it the test fails
//! and says so. The browser test needs Debian's `chromium` (as `zing3d-viewer`'s browser tests do): it
//! fails without it unless `ZING3D_SKIP_BROWSER_TESTS=1`; `ZING3D_CHROMIUM` names another binary.

use std::collections::BTreeSet;
use std::io::{BufRead, BufReader, Read, Write};
use std::net::TcpStream;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, ExitStatus, Stdio};
use std::sync::{Arc, Mutex, mpsc};
use std::time::{Duration, Instant};

use serde_json::Value;
use zing3d_graph::{SaveOptions, SceneGraph};
use zing3d_testdata::{chromium_or_skip, headless_chromium};

use super::{assert_same_text, data_dir, ok, zing3d};

/// How long `zing3d serve` may take to print its address.
const SERVE_START_TIMEOUT: Duration = Duration::from_secs(60);
/// How long the example client may take to stream, finish and wait for the living room.
const CLIENT_TIMEOUT: Duration = Duration::from_secs(600);
/// How long one headless Chromium run may take.
const CHROMIUM_TIMEOUT: Duration = Duration::from_secs(120);
/// Read timeout of one HTTP request.
const HTTP_TIMEOUT: Duration = Duration::from_secs(60);
/// Chromium's window, pixels.
const WINDOW_PX: (u32, u32) = (1400, 900);
/// Virtual time the page gets before Chromium dumps its DOM, milliseconds.
const VIRTUAL_TIME_BUDGET_MS: u32 = 10_000;
/// The stride of the living-room runs (as the other end-to-end tests use).
const STRIDE: &str = "5";

fn living_room() -> PathBuf {
    data_dir().join("icl_livingroom1")
}

fn replay_vlm() -> String {
    format!("replay:{}", living_room().join("reference_2dsg").display())
}

fn example_script() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../examples/stream_dataset.py")
}

/// A child process killed (and reaped) when dropped, so that a panicking test leaves none behind.
struct KillOnDrop(Child);

impl Drop for KillOnDrop {
    fn drop(&mut self) {
        self.0.kill().ok();
        self.0.wait().ok();
    }
}

/// A running `zing3d serve` on a free loopback port.
pub(crate) struct Server {
    _child: KillOnDrop,
    /// `127.0.0.1:PORT`.
    pub(crate) addr: String,
    /// Everything it wrote to stderr so far.
    log: Arc<Mutex<String>>,
}

impl Server {
    /// Starts `zing3d serve --port 0 ARGS` and waits for the address it prints.
    pub(crate) fn start(args: &[&str]) -> Self {
        let mut child = Command::new(env!("CARGO_BIN_EXE_zing3d"))
            .arg("serve")
            .args(["--port", "0"])
            .args(args)
            .env_remove("GEMINI_API_KEY")
            .env_remove("OPENAI_API_KEY")
            .env_remove("ZING3D_TOKEN")
            .env("ZING3D_CACHE_DIR", std::env::temp_dir().join("zing3d-test-cache"))
            .stdin(Stdio::null())
            .stdout(Stdio::null())
            .stderr(Stdio::piped())
            .spawn()
            .expect("start zing3d serve");
        let stderr = child.stderr.take().expect("stderr is piped");
        let child = KillOnDrop(child);
        let log = Arc::new(Mutex::new(String::new()));
        let (tx, rx) = mpsc::channel();
        let sink = Arc::clone(&log);
        // Reads stderr to its end, so the server never blocks on a full pipe.
        std::thread::spawn(move || {
            for line in BufReader::new(stderr).lines() {
                let Ok(line) = line else { break };
                if let Some(at) = line.find("listening on http://") {
                    let rest = &line[at + "listening on http://".len()..];
                    tx.send(rest.split('/').next().unwrap_or_default().to_string()).ok();
                }
                sink.lock().unwrap().push_str(&format!("{line}\n"));
            }
        });
        let addr = rx.recv_timeout(SERVE_START_TIMEOUT).unwrap_or_else(|_| {
            panic!(
                "zing3d serve printed no address within {SERVE_START_TIMEOUT:?}; stderr:\n{}",
                log.lock().unwrap()
            )
        });
        Self { _child: child, addr, log }
    }

    pub(crate) fn log(&self) -> String {
        self.log.lock().unwrap().clone()
    }

    /// `GET path` over a fresh connection: the status and the body.
    fn get(&self, path: &str, token: Option<&str>) -> (u16, String) {
        let mut s = TcpStream::connect(&self.addr).unwrap_or_else(|e| panic!("connect {}: {e}", self.addr));
        s.set_read_timeout(Some(HTTP_TIMEOUT)).unwrap();
        let auth = token.map(|t| format!("Authorization: Bearer {t}\r\n")).unwrap_or_default();
        write!(s, "GET {path} HTTP/1.1\r\nHost: {}\r\n{auth}Connection: close\r\n\r\n", self.addr).unwrap();
        let mut raw = Vec::new();
        s.read_to_end(&mut raw).unwrap_or_else(|e| panic!("GET {path}: {e}"));
        let end = raw.windows(4).position(|w| w == b"\r\n\r\n").expect("a response head");
        let head = String::from_utf8_lossy(&raw[..end]).into_owned();
        let body = &raw[end + 4..];
        let status = head.split_whitespace().nth(1).and_then(|s| s.parse().ok()).expect("a status line");
        let length: usize = head
            .lines()
            .find_map(|l| l.split_once(':').filter(|(k, _)| k.eq_ignore_ascii_case("content-length")))
            .map(|(_, v)| v.trim().parse().expect("a numeric Content-Length"))
            .unwrap_or_else(|| panic!("GET {path}: no Content-Length in\n{head}"));
        assert_eq!(body.len(), length, "GET {path}: the body is not Content-Length long");
        (status, String::from_utf8(body.to_vec()).expect("a UTF-8 body"))
    }

    pub(crate) fn get_json(&self, path: &str, token: Option<&str>) -> Value {
        let (status, body) = self.get(path, token);
        assert_eq!(status, 200, "GET {path}: {body}\nserver log:\n{}", self.log());
        serde_json::from_str(&body).unwrap_or_else(|e| panic!("GET {path}: not JSON ({e}): {body}"))
    }
}

/// Runs `cmd` with stdout and stderr in files under `work`, killing it after `timeout`.
fn run_with_timeout(
    mut cmd: Command,
    work: &Path,
    what: &str,
    timeout: Duration,
) -> (ExitStatus, String, String) {
    let (out_path, err_path) = (work.join(format!("{what}.stdout")), work.join(format!("{what}.stderr")));
    let child = cmd
        .stdin(Stdio::null())
        .stdout(std::fs::File::create(&out_path).unwrap())
        .stderr(std::fs::File::create(&err_path).unwrap())
        .spawn()
        .unwrap_or_else(|e| panic!("cannot start {what}: {e}"));
    let mut child = KillOnDrop(child);
    let start = Instant::now();
    let status = loop {
        if let Some(status) = child.0.try_wait().unwrap() {
            break status;
        }
        assert!(
            start.elapsed() < timeout,
            "{what} did not finish within {timeout:?}; stdout:\n{}\nstderr:\n{}",
            std::fs::read_to_string(&out_path).unwrap_or_default(),
            std::fs::read_to_string(&err_path).unwrap_or_default()
        );
        std::thread::sleep(Duration::from_millis(100));
    };
    let read = |p: &Path| std::fs::read_to_string(p).unwrap_or_default();
    (status, read(&out_path), read(&err_path))
}

/// `zing3d build` of the living room (every 5th frame, replayed answers), once per test binary, into a
/// folder of the test target directory; its graph.json.
fn built_living_room() -> &'static Path {
    static BUILT: std::sync::OnceLock<PathBuf> = std::sync::OnceLock::new();
    BUILT.get_or_init(|| {
        let out = PathBuf::from(env!("CARGO_TARGET_TMPDIR"))
            .join(format!("cli-living-room-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&out);
        build_living_room(&out)
    })
}

fn build_living_room(out: &Path) -> PathBuf {
    let icl = living_room();
    let replay = replay_vlm();
    ok(&zing3d(
        &[
            "build",
            icl.to_str().unwrap(),
            "--stride",
            STRIDE,
            "--vlm",
            &replay,
            "--out",
            out.to_str().unwrap(),
        ],
        &[],
    ));
    out.join("graph.json")
}

/// A graph's JSON with clouds, the map references left out (a build names its map files, a session
/// serves its map at `/map`).
fn canonical(text: &str) -> String {
    let mut g = SceneGraph::from_json_str(text).unwrap();
    g.building_mut().map = None;
    let floors = g.floors().iter().map(|f| zing3d_graph::FloorNode { map: None, ..f.clone() }).collect();
    let stairs = g.stairs().to_vec();
    g.set_floor_layer(floors, stairs).unwrap();
    g.to_json_string(&SaveOptions { include_clouds: true, pretty: true }).unwrap()
}

/// Fails, saying what to install, unless `python3` can import `requests`.
fn require_python_requests() {
    let probe = Command::new("python3").args(["-c", "import requests"]).output();
    match probe {
        Ok(out) if out.status.success() => {}
        Ok(out) => panic!(
            "the example client needs the Python package `requests`: `pip install requests` \
             (python3 -c \"import requests\" said: {})",
            String::from_utf8_lossy(&out.stderr).trim()
        ),
        Err(e) => panic!("the example client needs python3 with `requests` (`pip install requests`): {e}"),
    }
}

#[test]
fn the_python_example_streams_the_living_room_to_the_graph_of_build() {
    require_python_requests();
    let tmp = tempfile::tempdir().unwrap();
    let icl = living_room();
    let expected = canonical(&std::fs::read_to_string(built_living_room()).unwrap());
    // The session must use the world up that zing3d's reader estimates for these frames.
    let inspect: Value = serde_json::from_str(&ok(&zing3d(
        &["inspect", icl.to_str().unwrap(), "--stride", STRIDE, "--json"],
        &[],
    )))
    .unwrap();
    let up: Vec<String> =
        inspect["world_up"].as_array().unwrap().iter().map(|v| v.as_f64().unwrap().to_string()).collect();

    let store = tmp.path().join("store");
    let server = Server::start(&["--store", store.to_str().unwrap(), "--vlm", &replay_vlm()]);
    let mut python = Command::new("python3");
    python
        .arg(example_script())
        .args(["--server", &format!("http://{}", server.addr)])
        .arg(&icl)
        // `=`: a value such as "-0,-1,-0" would read as an option.
        .args(["--stride", STRIDE, &format!("--world-up={}", up.join(","))])
        .env_remove("ZING3D_TOKEN");
    let (status, stdout, stderr) = run_with_timeout(python, tmp.path(), "stream_dataset", CLIENT_TIMEOUT);
    assert!(
        status.success(),
        "the example client failed ({status}); stdout:\n{stdout}\nstderr:\n{stderr}\nserver log:\n{}",
        server.log()
    );
    let id = stdout
        .lines()
        .find_map(|l| l.strip_prefix("session "))
        .unwrap_or_else(|| panic!("the client named no session: {stdout}"))
        .trim()
        .to_string();

    let summary = server.get_json(&format!("/api/v1/sessions/{id}"), None);
    assert_eq!(summary["state"], "done", "{summary}");
    assert_eq!(
        (summary["frames_received"].as_u64(), summary["frames_kept"].as_u64()),
        (Some(211), Some(43)),
        "every frame posted, every 5th kept: {summary}"
    );
    assert_eq!((summary["chunks_applied"].as_u64(), summary["chunks_failed"].as_u64()), (Some(5), Some(0)));

    let v = server.get_json(&format!("/api/v1/sessions/{id}/graph?clouds=true"), None);
    assert_eq!(v["version"], summary["version"], "the graph of the last version");
    let served = canonical(&v["graph"].to_string());
    assert_same_text(&expected, &served, "the graph the example client streamed vs zing3d build");

    // The client reports the counts of the finished graph and where to fetch it.
    let g = SceneGraph::from_json_str(&v["graph"].to_string()).unwrap();
    let counts = format!(
        "done: {} objects, {} rooms, {} relations",
        g.num_objects(),
        g.num_rooms(),
        g.num_relations()
    );
    assert!(stdout.contains(&counts), "no {counts:?} in the client's output:\n{stdout}");
    assert!(stdout.contains(&format!("/api/v1/sessions/{id}/graph")), "{stdout}");
}

/// Percent-encodes everything but unreserved characters (for a URL fragment's value).
fn percent_encode(s: &str) -> String {
    s.bytes()
        .map(|b| {
            if b.is_ascii_alphanumeric() || b"-_.~".contains(&b) {
                (b as char).to_string()
            } else {
                format!("%{b:02X}")
            }
        })
        .collect()
}

/// The value of attribute `name` in an HTML start tag.
fn attr<'a>(tag: &'a str, name: &str) -> Option<&'a str> {
    let open = format!(" {name}=\"");
    let start = tag.find(&open)? + open.len();
    Some(&tag[start..start + tag[start..].find('"')?])
}

#[test]
fn the_live_viewer_page_shows_a_served_graph_and_answers_a_query() {
    let test = "the_live_viewer_page_shows_a_served_graph_and_answers_a_query";
    let Some(chromium) = chromium_or_skip(test) else { return };
    let tmp = tempfile::tempdir().unwrap();
    let graph_path = built_living_room();
    let graph = SceneGraph::from_json_str(&std::fs::read_to_string(graph_path).unwrap()).unwrap();
    let ids: BTreeSet<String> = graph.objects().map(|(id, _)| id.0.to_string()).collect();
    let label = graph.objects().next().map(|(_, o)| o.label().to_string()).expect("the graph has objects");
    let token = "serve-client-test-token-3f9a";
    let server = Server::start(&["--graph", graph_path.to_str().unwrap(), "--token", token]);
    // The token guards the API the page calls.
    assert_eq!(server.get("/api/v1/sessions", None).0, 401);

    let query = format!("go near the {label}");
    let url = format!("http://{}/#token={token}&query={}", server.addr, percent_encode(&query));
    let mut cmd =
        headless_chromium(&chromium, &tmp.path().join("profile"), WINDOW_PX, VIRTUAL_TIME_BUDGET_MS);
    cmd.arg("--dump-dom").arg(&url);
    let (status, dom, stderr) = run_with_timeout(cmd, tmp.path(), "chromium", CHROMIUM_TIMEOUT);
    assert!(status.success(), "chromium failed ({status}) on {url}; stderr:\n{stderr}");

    let start = dom.find("<body").unwrap_or_else(|| panic!("no <body> in the dumped DOM:\n{dom}"));
    let body = &dom[start..start + dom[start..].find('>').expect("the body tag ends")];
    let n = graph.num_objects().to_string();
    assert_eq!(attr(body, "data-live"), Some("1"), "not the live page: {body}");
    assert!(
        attr(body, "data-live-version").is_some(),
        "no model drawn: {body}\nserver log:\n{}",
        server.log()
    );
    assert_eq!(attr(body, "data-live-state"), Some("read-only"), "{body}");
    assert_eq!(attr(body, "data-object-count"), Some(n.as_str()), "{body}");
    assert!(dom.contains(&format!("<span id=\"object-count\">{n}<")), "the panel does not count {n} objects");
    assert_eq!(attr(body, "data-query-state"), Some("ok"), "the query was not answered: {body}");
    assert_eq!(attr(body, "data-query"), Some(query.as_str()), "{body}");
    let goal = attr(body, "data-query-goal").unwrap_or_else(|| panic!("no query goal drawn: {body}"));
    assert!(ids.contains(goal), "the goal {goal} is not an object of the graph ({ids:?})");
}

#[test]
fn the_live_page_of_a_session_that_is_over_named_in_the_url_ends_its_stream() {
    // Issue 22, item 2: with `?session=ID` of a session already over, the page opened an event stream
    // that never ended, so a headless `--dump-dom` never finished.
    let test = "the_live_page_of_a_session_that_is_over_named_in_the_url_ends_its_stream";
    let Some(chromium) = chromium_or_skip(test) else { return };
    let tmp = tempfile::tempdir().unwrap();
    let graph_path = built_living_room();
    let server = Server::start(&["--graph", graph_path.to_str().unwrap()]);
    let url = format!("http://{}/?session={}", server.addr, zing3d_server::READ_ONLY_SESSION);
    let mut cmd =
        headless_chromium(&chromium, &tmp.path().join("profile"), WINDOW_PX, VIRTUAL_TIME_BUDGET_MS);
    cmd.arg("--dump-dom").arg(&url);
    let (status, dom, stderr) = run_with_timeout(cmd, tmp.path(), "chromium", Duration::from_secs(60));
    assert!(status.success(), "chromium failed ({status}) on {url}; stderr:\n{stderr}");
    let start = dom.find("<body").unwrap_or_else(|| panic!("no <body> in the dumped DOM:\n{dom}"));
    let body = &dom[start..start + dom[start..].find('>').expect("the body tag ends")];
    assert_eq!(attr(body, "data-live-state"), Some("read-only"), "{body}");
    assert_eq!(attr(body, "data-live-stream"), Some("ended"), "{body}");
}
