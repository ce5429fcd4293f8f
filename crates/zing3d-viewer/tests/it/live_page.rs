//! The live page in headless Chromium against a fake of the server's API (a few lines of HTTP on a
//! loopback port, recording the query requests): the query box's pose ("from"), set by `#pose=` or by a
//! click on the floor, reaches the query request, is marked in the scene, and stays until cleared; the
//! "Camera" button (and `#pose=camera`) takes the summary's `camera_in_world`, and is disabled without one.
//! `ZING3D_VIEWER_SHOT_DIR` keeps a screenshot of the page with a pose and its path there.

use std::io::{Read, Write};
use std::net::{TcpListener, TcpStream};
use std::sync::{Arc, Mutex};
use std::time::Duration;

use serde_json::{Value, json};
use zing3d_viewer::{LiveViewerOptions, ViewerOptions, live_viewer_html, view_model_json};

use crate::browser::{Capture, body_attribute, body_tag, keep_screenshot, run_chromium};
use crate::fixture::flat;

/// The one session the fake serves; over (`done`), so the page opens no event stream and a
/// `--dump-dom` under virtual time returns.
const SESSION: &str = "fake-session";
/// A query the tests ask.
const QUERY: &str = "go near the sofa";
/// Read timeout of one request to the fake.
const REQUEST_TIMEOUT: Duration = Duration::from_secs(20);

/// A fake of the zing3d server's API for the live page: the session list and summary (with
/// `camera_in_world` when it has a camera position), the view model, and queries, whose request bodies
/// it keeps. It answers a query with a path from the pose when the
/// request has one, as the server does.
struct FakeApi {
    /// `127.0.0.1:PORT`.
    addr: String,
    /// The bodies of the query requests received, in order.
    queries: Arc<Mutex<Vec<Value>>>,
}

struct Served {
    page: String,
    model: Value,
    goal: u64,
    camera: Option<[f64; 3]>,
    queries: Arc<Mutex<Vec<Value>>>,
}

impl FakeApi {
    /// Serves `page` at `/` and `model` as the session's view model (version 1); a thread a connection.
    fn start(page: String, model: Value) -> Self {
        Self::with_camera(page, model, None)
    }

    /// As [`FakeApi::start`], the summaries carrying `camera` as `camera_in_world` when given.
    fn with_camera(page: String, model: Value, camera: Option<[f64; 3]>) -> Self {
        let goal = model["objects"]
            .as_array()
            .and_then(|objects| objects.iter().find(|o| o["label"] == "sofa"))
            .and_then(|o| o["id"].as_u64())
            .expect("the fixture has a sofa");
        let listener = TcpListener::bind("127.0.0.1:0").expect("a loopback port");
        let addr = listener.local_addr().expect("its address").to_string();
        let queries = Arc::new(Mutex::new(Vec::new()));
        let served = Arc::new(Served { page, model, goal, camera, queries: Arc::clone(&queries) });
        std::thread::spawn(move || {
            for stream in listener.incoming().flatten() {
                let served = Arc::clone(&served);
                std::thread::spawn(move || served.answer(stream));
            }
        });
        Self { addr, queries }
    }

    /// The query bodies received since the last call.
    fn take_queries(&self) -> Vec<Value> {
        std::mem::take(&mut *self.queries.lock().expect("not poisoned"))
    }
}

impl Served {
    fn answer(&self, mut stream: TcpStream) {
        stream.set_read_timeout(Some(REQUEST_TIMEOUT)).ok();
        let Some((method, path, body)) = read_request(&mut stream) else { return };
        let mut summary = json!({"id": SESSION, "state": "done", "version": 1, "objects": 11, "rooms": 2});
        if let Some(camera) = self.camera {
            summary["camera_in_world"] = json!(camera);
        }
        let (status, kind, text) = match (method.as_str(), path.split('?').next().unwrap_or_default()) {
            ("GET", "/") => (200, "text/html; charset=utf-8", self.page.clone()),
            ("GET", "/api/v1/sessions") => {
                (200, "application/json", json!({"sessions": [summary]}).to_string())
            }
            ("GET", p) if p == format!("/api/v1/sessions/{SESSION}") => {
                (200, "application/json", summary.to_string())
            }
            ("GET", p) if p == format!("/api/v1/sessions/{SESSION}/view-model") => {
                (200, "application/json", json!({"version": 1, "model": self.model}).to_string())
            }
            ("POST", p) if p == format!("/api/v1/sessions/{SESSION}/query") => {
                let request: Value = serde_json::from_slice(&body).unwrap_or(Value::Null);
                let answer = self.query_result(&request);
                self.queries.lock().expect("not poisoned").push(request);
                (200, "application/json", answer.to_string())
            }
            _ => (
                404,
                "application/json",
                json!({"error": {"status": 404, "code": "not_found", "message": path}}).to_string(),
            ),
        };
        let head = format!(
            "HTTP/1.1 {status} X\r\nContent-Type: {kind}\r\nContent-Length: {}\r\nCache-Control: no-store\r\nConnection: close\r\n\r\n",
            text.len()
        );
        stream.write_all(head.as_bytes()).and_then(|()| stream.write_all(text.as_bytes())).ok();
    }

    /// A QueryResult: the sofa, a target beside it, and with a pose a path from under the pose.
    fn query_result(&self, request: &Value) -> Value {
        let target = [6.5, 2.2, 0.0];
        let path = request["pose"].as_array().map(|p| {
            let at = |i: usize| p.get(i).and_then(Value::as_f64).unwrap_or(f64::NAN);
            json!([[at(0), at(1), 0.0], target])
        });
        json!({
            "query": request["query"], "ranker": "fake",
            "goal": {"id": self.goal, "kind": "object", "label": "sofa", "room": "living room"},
            "target": {"position": target, "distance_to_goal_m": 0.6, "yaw_deg": 90.0},
            "path": path, "path_length_m": path.as_ref().map(|_| 3.0),
            "rooms_on_path": [], "floors_on_path": [], "kept": [], "warnings": [],
        })
    }
}

/// Reads one HTTP/1.1 request: its method, path and body.
fn read_request(stream: &mut TcpStream) -> Option<(String, String, Vec<u8>)> {
    let mut raw = Vec::new();
    let mut buf = [0u8; 8192];
    let end = loop {
        if let Some(end) = raw.windows(4).position(|w| w == b"\r\n\r\n") {
            break end;
        }
        let n = stream.read(&mut buf).ok().filter(|&n| n > 0)?;
        raw.extend_from_slice(&buf[..n]);
    };
    let head = String::from_utf8_lossy(&raw[..end]).into_owned();
    let mut words = head.split_whitespace();
    let (method, path) = (words.next()?.to_owned(), words.next()?.to_owned());
    let length: usize = head
        .lines()
        .find_map(|l| l.split_once(':').filter(|(k, _)| k.eq_ignore_ascii_case("content-length")))
        .and_then(|(_, v)| v.trim().parse().ok())
        .unwrap_or(0);
    let mut body = raw[end + 4..].to_vec();
    while body.len() < length {
        let n = stream.read(&mut buf).ok().filter(|&n| n > 0)?;
        body.extend_from_slice(&buf[..n]);
    }
    Some((method, path, body))
}

/// The live page, with `probe` (a module script) before `</body>` when given.
fn live_page(probe: Option<&str>) -> String {
    let page = live_viewer_html(&LiveViewerOptions::default()).expect("live page");
    match probe {
        Some(script) => {
            page.replacen("</body>", &format!("<script type=\"module\">{script}</script></body>"), 1)
        }
        None => page,
    }
}

/// The view model of the fixture flat.
fn flat_model() -> Value {
    let json = view_model_json(&flat(), &ViewerOptions::default()).expect("model");
    serde_json::from_str(&json).expect("model JSON")
}

/// The body attribute `name` as numbers ("x,y,z").
fn numbers(dom: &str, name: &str) -> Vec<f64> {
    let text = body_attribute(dom, name).unwrap_or_else(|| panic!("no {name}: {}", body_tag(dom)));
    text.split(',').map(|v| v.parse().unwrap_or_else(|_| panic!("{name}={text:?}"))).collect()
}

fn assert_near(got: &[f64], want: [f64; 3], tolerance: f64, what: &str) {
    let far = got.len() != 3 || got.iter().zip(want).any(|(g, w)| (g - w).abs() > tolerance);
    assert!(!far, "{what}: {got:?}, expected {want:?} within {tolerance}");
}

#[test]
fn a_pose_in_the_hash_is_sent_with_the_query_and_marked() {
    let Some(bin) = zing3d_testdata::chromium_or_skip("a_pose_in_the_hash_is_sent_with_the_query_and_marked")
    else {
        return;
    };
    let dir = tempfile::tempdir().expect("tempdir");
    let api = FakeApi::start(live_page(None), flat_model());
    let query = QUERY.replace(' ', "%20");

    // A pose in the kitchen: the request carries it, the page marks it on the kitchen floor (z = 0).
    let url = format!("http://{}/#pose=1,0.6,0.3&query={query}", api.addr);
    let dom = run_chromium(&bin, dir.path(), &url, Capture::Dom, &[]);
    let body = body_tag(&dom);
    assert!(!body.contains("data-error"), "the page raised: {body}");
    assert_eq!(body_attribute(&dom, "data-query-state"), Some("ok"), "{body}");
    assert_eq!(body_attribute(&dom, "data-query-pose"), Some("1,0.6,0.3"), "{body}");
    assert_eq!(body_attribute(&dom, "data-pose-marker"), Some("1.00,0.60,0.00"), "{body}");
    assert!(dom.contains("from (1.00, 0.60, 0.30)"), "the pose is shown as text");
    assert_eq!(api.take_queries(), [json!({"query": QUERY, "pose": [1, 0.6, 0.3]})]);
    if std::env::var_os("ZING3D_VIEWER_SHOT_DIR").is_some() {
        let shot = dir.path().join("live-pose.png");
        run_chromium(&bin, dir.path(), &url, Capture::Screenshot(&shot), &[]);
        keep_screenshot(&shot, "live-pose.png");
        api.take_queries();
    }

    // No pose: the body is as before poses.
    let url = format!("http://{}/#query={query}", api.addr);
    let dom = run_chromium(&bin, dir.path(), &url, Capture::Dom, &[]);
    assert_eq!(body_attribute(&dom, "data-query-state"), Some("ok"), "{}", body_tag(&dom));
    assert_eq!(body_attribute(&dom, "data-query-pose"), None);
    assert_eq!(body_attribute(&dom, "data-pose-marker"), None);
    assert_eq!(api.take_queries(), [json!({"query": QUERY})]);

    // A pose that is not three numbers is said to be so, and the query goes without one.
    let url = format!("http://{}/#pose=1,2&query={query}", api.addr);
    let dom = run_chromium(&bin, dir.path(), &url, Capture::Dom, &[]);
    assert!(dom.contains("#pose=1,2 is not X,Y,Z"), "the bad pose is named: {}", body_tag(&dom));
    assert_eq!(body_attribute(&dom, "data-query-pose"), None);
    assert_eq!(api.take_queries(), [json!({"query": QUERY})]);
}

/// Waits for the page, then picks the floor three times through the page's own controls (the "Pick on
/// floor" button, then pointer events on the canvas at a world point's place on screen), asking the
/// query after each, and keeps what the page shows on <body> (data-probe-*).
const PICK_PROBE: &str = r#"
(async () => {
  const b = document.body.dataset;
  const wait = async (ok, what) => {
    for (let i = 0; i < 400 && !ok(); i++) await new Promise((r) => setTimeout(r, 25));
    if (!ok()) throw new Error(`timed out waiting for ${what}`);
  };
  await wait(() => b.ready === '1' && b.liveVersion === '1', 'the model');
  if (b.webgl !== '1') throw new Error('no WebGL');
  const viewer = window.zing3dViewer;
  const centroid = (name) => viewer.model.rooms.find((r) => r.name === name).region.centroid;
  const canvas = document.querySelector('#viewport canvas');
  const pickAndAsk = async (n, point) => {
    document.getElementById('pose-pick').click();
    b[`probePicking${n}`] = b.posePicking;
    const at = viewer.view.clientPointOf(point);
    for (const type of ['pointerdown', 'pointerup']) {
      canvas.dispatchEvent(new PointerEvent(type, {
        clientX: at.x, clientY: at.y, button: 0, pointerId: 1, pointerType: 'mouse', isPrimary: true, bubbles: true,
      }));
    }
    b[`probePose${n}`] = b.queryPose;
    b[`probeMarker${n}`] = b.poseMarker;
    document.getElementById('query-input').value = 'go near the sofa';
    document.getElementById('query-form').requestSubmit();
    await wait(() => b.queryState === 'ok', `the answer ${n}`);
  };
  const floors = document.getElementById('floor-select');
  const showFloor = (value) => {
    floors.value = value;
    floors.dispatchEvent(new Event('change'));
  };
  // Storey 1 shown: the living room's floor (3 m up), then the kitchen's place (its room is on storey 0,
  // not shown), which lands on storey 1's plane.
  showFloor('1');
  await pickAndAsk(1, centroid('living room'));
  await pickAndAsk(2, centroid('kitchen'));
  // Every storey shown: the kitchen's floor.
  showFloor('');
  await pickAndAsk(3, centroid('kitchen'));
  b.probeDone = '1';
})().catch((e) => { document.body.dataset.probeError = String(e && e.stack ? e.stack : e); });
"#;

/// The fixture flat on two storeys: the kitchen on floor 0 (z = 0), the living room on floor 1, its
/// floor 3 m up.
fn two_storey_model() -> Value {
    let mut model = flat_model();
    let raise = |points: &mut Value| {
        for p in points.as_array_mut().expect("points") {
            p[2] = (p[2].as_f64().expect("a number") + 3.0).into();
        }
    };
    for room in model["rooms"].as_array_mut().expect("rooms") {
        let upstairs = room["name"] == "living room";
        room["floor"] = u32::from(upstairs).into();
        if upstairs {
            raise(&mut room["corners"]);
            raise(&mut room["region"]["polygon"]);
            room["region"]["centroid"][2] = 3.0.into();
        }
    }
    model
}

#[test]
fn a_floor_in_the_hash_is_shown_once_the_live_graph_has_it() {
    let test = "a_floor_in_the_hash_is_shown_once_the_live_graph_has_it";
    let Some(bin) = zing3d_testdata::chromium_or_skip(test) else { return };
    let dir = tempfile::tempdir().expect("tempdir");
    let api = FakeApi::start(live_page(None), two_storey_model());
    // The page starts empty; the model with its two floors arrives from the API afterwards.
    let dom = run_chromium(&bin, dir.path(), &format!("http://{}/#floor=1", api.addr), Capture::Dom, &[]);
    let body = body_tag(&dom);
    assert!(!body.contains("data-error"), "the page raised: {body}");
    assert_eq!(body_attribute(&dom, "data-live-version"), Some("1"), "{body}");
    assert_eq!(body_attribute(&dom, "data-floors"), Some("2"), "{body}");
    assert_eq!(body_attribute(&dom, "data-floor"), Some("1"), "the hash's floor is shown: {body}");
    // A floor the graph does not have shows every floor.
    let dom = run_chromium(&bin, dir.path(), &format!("http://{}/#floor=7", api.addr), Capture::Dom, &[]);
    assert_eq!(body_attribute(&dom, "data-floor").unwrap_or(""), "", "{}", body_tag(&dom));
}

#[test]
fn picking_the_floor_sets_the_pose_on_the_floor_of_the_storey_shown() {
    let test = "picking_the_floor_sets_the_pose_on_the_floor_of_the_storey_shown";
    let Some(bin) = zing3d_testdata::chromium_or_skip(test) else { return };
    let dir = tempfile::tempdir().expect("tempdir");
    let model = two_storey_model();
    let centroid = |name: &str| -> [f64; 3] {
        let room = model["rooms"].as_array().unwrap().iter().find(|r| r["name"] == name).expect("the room");
        let c = &room["region"]["centroid"];
        [0, 1, 2].map(|i| c[i].as_f64().expect("a number"))
    };
    let (living, kitchen) = (centroid("living room"), centroid("kitchen"));
    let api = FakeApi::start(live_page(Some(PICK_PROBE)), model);
    let dom = run_chromium(&bin, dir.path(), &format!("http://{}/", api.addr), Capture::Dom, &[]);
    let body = body_tag(&dom);
    assert!(!body.contains("data-probe-error") && !body.contains("data-error"), "{body}");
    assert_eq!(body_attribute(&dom, "data-probe-done"), Some("1"), "{body}");
    assert_eq!(body_attribute(&dom, "data-probe-picking1"), Some("1"), "the button arms the pick");
    assert_eq!(body_attribute(&dom, "data-pose-picking"), None, "a click disarms it");

    // Picked poses lie 0.3 m above the floor under the click (PICKED_POSE_ABOVE_FLOOR_M).
    let pose1 = numbers(&dom, "data-probe-pose1");
    assert_near(&pose1, [living[0], living[1], 3.3], 0.05, "the living room's floor");
    assert_near(&numbers(&dom, "data-probe-marker1"), [living[0], living[1], 3.0], 0.06, "its marker");
    let pose2 = numbers(&dom, "data-probe-pose2");
    assert!((pose2[2] - 3.3).abs() < 1e-6, "storey 1's plane, not the kitchen's floor: {pose2:?}");
    assert!(
        pose2[0] < kitchen[0] && pose2[1] < kitchen[1],
        "short of the kitchen, toward the camera: {pose2:?}"
    );
    let pose3 = numbers(&dom, "data-probe-pose3");
    assert_near(&pose3, [kitchen[0], kitchen[1], 0.3], 0.05, "the kitchen's floor");
    assert_eq!(body_attribute(&dom, "data-query-pose").map(str::to_owned), Some(join(&pose3)));

    // Each query carried the pose set when it was asked.
    let queries = api.take_queries();
    assert_eq!(queries.len(), 3, "{queries:?}");
    for (q, pose) in queries.iter().zip([&pose1, &pose2, &pose3]) {
        assert_eq!(q["query"], QUERY);
        assert_eq!(q["pose"], json!(pose), "{q}");
    }
}

fn join(values: &[f64]) -> String {
    values.iter().map(f64::to_string).collect::<Vec<_>>().join(",")
}

/// Waits for the model, then presses "Camera" and asks the query, keeping on <body> (data-probe-*)
/// whether the button was disabled, its title, the pose after the press and the pose's text.
const CAMERA_PROBE: &str = r#"
(async () => {
  const b = document.body.dataset;
  const wait = async (ok, what) => {
    for (let i = 0; i < 400 && !ok(); i++) await new Promise((r) => setTimeout(r, 25));
    if (!ok()) throw new Error(`timed out waiting for ${what}`);
  };
  await wait(() => b.liveVersion === '1', 'the model');
  const button = document.getElementById('pose-camera');
  b.probeDisabled = String(button.disabled);
  b.probeTitle = button.title;
  button.click();
  b.probePose = b.queryPose ?? 'none';
  document.getElementById('query-input').value = 'go near the sofa';
  document.getElementById('query-form').requestSubmit();
  await wait(() => b.queryState === 'ok', 'the answer');
  b.probeText = document.getElementById('query-pose').textContent;
  b.probeDone = '1';
})().catch((e) => { document.body.dataset.probeError = String(e && e.stack ? e.stack : e); });
"#;

#[test]
fn the_camera_button_sets_the_pose_to_the_camera_position_and_is_disabled_without_one() {
    let test = "the_camera_button_sets_the_pose_to_the_camera_position_and_is_disabled_without_one";
    let Some(bin) = zing3d_testdata::chromium_or_skip(test) else { return };
    let dir = tempfile::tempdir().expect("tempdir");
    // A camera 1.45 m above the kitchen floor.
    let camera = [1.2, 0.6, 1.45];
    let query = QUERY.replace(' ', "%20");

    // "Camera": the next query carries exactly the camera position, kept as is.
    let api = FakeApi::with_camera(live_page(Some(CAMERA_PROBE)), flat_model(), Some(camera));
    let dom = run_chromium(&bin, dir.path(), &format!("http://{}/", api.addr), Capture::Dom, &[]);
    let body = body_tag(&dom);
    assert!(!body.contains("data-probe-error") && !body.contains("data-error"), "{body}");
    assert_eq!(body_attribute(&dom, "data-probe-done"), Some("1"), "{body}");
    assert_eq!(body_attribute(&dom, "data-probe-disabled"), Some("false"), "{body}");
    assert_eq!(body_attribute(&dom, "data-probe-pose"), Some("1.2,0.6,1.45"), "{body}");
    assert_eq!(body_attribute(&dom, "data-probe-text"), Some("from camera (1.20, 0.60, 1.45)"), "{body}");
    assert_eq!(
        body_attribute(&dom, "data-pose-marker"),
        Some("1.20,0.60,0.00"),
        "on the kitchen floor: {body}"
    );
    assert!(dom.contains(r#"data-camera="1.2,0.6,1.45""#), "the progress carries the camera");
    assert_eq!(api.take_queries(), [json!({"query": QUERY, "pose": camera})]);

    // `#pose=camera`: the pose is the camera's once the summary has it, before `#query=` is asked.
    let api = FakeApi::with_camera(live_page(None), flat_model(), Some(camera));
    let url = format!("http://{}/#pose=camera&query={query}", api.addr);
    let dom = run_chromium(&bin, dir.path(), &url, Capture::Dom, &[]);
    assert_eq!(body_attribute(&dom, "data-query-state"), Some("ok"), "{}", body_tag(&dom));
    assert!(dom.contains("from camera (1.20, 0.60, 1.45)"), "the pose is shown as the camera's");
    assert_eq!(api.take_queries(), [json!({"query": QUERY, "pose": camera})]);

    // No camera position in the summary: the button is disabled and says why, pressing it sets nothing,
    // and the queries go without a pose.
    let api = FakeApi::start(live_page(Some(CAMERA_PROBE)), flat_model());
    let dom = run_chromium(&bin, dir.path(), &format!("http://{}/", api.addr), Capture::Dom, &[]);
    let body = body_tag(&dom);
    assert_eq!(body_attribute(&dom, "data-probe-done"), Some("1"), "{body}");
    assert_eq!(body_attribute(&dom, "data-probe-disabled"), Some("true"), "{body}");
    assert!(
        body_attribute(&dom, "data-probe-title").is_some_and(|t| t.contains("No camera position")),
        "{body}"
    );
    assert_eq!(body_attribute(&dom, "data-probe-pose"), Some("none"), "{body}");
    assert_eq!(body_attribute(&dom, "data-query-pose"), None, "{body}");
    assert!(!dom.contains("data-camera="), "no camera in the progress");
    assert_eq!(api.take_queries(), [json!({"query": QUERY})]);
    let api = FakeApi::start(live_page(None), flat_model());
    let url = format!("http://{}/#pose=camera&query={query}", api.addr);
    let dom = run_chromium(&bin, dir.path(), &url, Capture::Dom, &[]);
    assert_eq!(body_attribute(&dom, "data-query-state"), Some("ok"), "{}", body_tag(&dom));
    assert!(dom.contains("from the camera, once its position is known"), "{}", body_tag(&dom));
    assert_eq!(api.take_queries(), [json!({"query": QUERY})]);
}
