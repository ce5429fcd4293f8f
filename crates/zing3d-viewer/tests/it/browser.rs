//! The page in headless Chromium (software WebGL through SwiftShader): it draws a non-blank scene, lists
//! every object, filters by label, and says so when WebGL is missing.
//!
//! Needs Debian's `chromium` (`apt-get install -y --no-install-recommends chromium`; `.ci/run` installs
//! it). Without it these tests fail, unless `ZING3D_SKIP_BROWSER_TESTS=1` is set. `ZING3D_CHROMIUM`
//! names another binary; `ZING3D_VIEWER_SHOT_DIR` keeps the screenshots there for a look.

use std::path::{Path, PathBuf};
use std::process::Stdio;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::time::{Duration, Instant};

use zing3d_graph::{SaveOptions, SceneGraph};
use zing3d_testdata::{chromium_or_skip, headless_chromium};
use zing3d_viewer::{ViewerOptions, viewer_html};

use crate::fixture::{HOSTILE_LABEL, Up, flat, flat_with};

const WINDOW_PX: (u32, u32) = (1200, 800);
/// Width of the side panel (`#panel` in viewer.css); the 3D canvas is right of it.
const PANEL_WIDTH_PX: u32 = 330;
/// The renderer's clear colour (`CLEAR_COLOR` in assets/app/common.js).
const CLEAR_RGB: [u8; 3] = [0x14, 0x17, 0x1d];
/// The side panel's background (`--panel` in viewer.css): a few levels lighter than the clear colour.
const PANEL_RGB: [u8; 3] = [0x18, 0x1b, 0x21];
/// Virtual time the page gets before Chromium captures it, milliseconds.
const VIRTUAL_TIME_BUDGET_MS: u32 = 8000;
/// Wall-clock limit for one Chromium run.
const CHROMIUM_TIMEOUT: Duration = Duration::from_secs(120);

/// What Chromium is asked to capture.
pub(crate) enum Capture<'a> {
    Screenshot(&'a Path),
    Dom,
}

/// Runs headless Chromium on `url`; returns stdout (the DOM for [`Capture::Dom`]).
pub(crate) fn run_chromium(
    bin: &Path,
    work: &Path,
    url: &str,
    capture: Capture<'_>,
    extra: &[&str],
) -> String {
    static RUN: AtomicUsize = AtomicUsize::new(0);
    let profile = work.join(format!("profile-{}", RUN.fetch_add(1, Ordering::Relaxed)));
    let mut cmd = headless_chromium(bin, &profile, WINDOW_PX, VIRTUAL_TIME_BUDGET_MS);
    cmd.args(extra);
    match capture {
        Capture::Screenshot(p) => cmd.arg(format!("--screenshot={}", p.display())),
        Capture::Dom => cmd.arg("--dump-dom"),
    };
    let out_path = work.join(format!("{}.stdout", profile.display()));
    let err_path = work.join(format!("{}.stderr", profile.display()));
    let stdout = std::fs::File::create(&out_path).expect("stdout file");
    let stderr = std::fs::File::create(&err_path).expect("stderr file");
    let mut child = cmd
        .arg(url)
        .stdin(Stdio::null())
        .stdout(stdout)
        .stderr(stderr)
        .spawn()
        .unwrap_or_else(|e| panic!("cannot start {}: {e}", bin.display()));
    let start = Instant::now();
    let status = loop {
        if let Some(status) = child.try_wait().expect("waits") {
            break status;
        }
        if start.elapsed() > CHROMIUM_TIMEOUT {
            child.kill().ok();
            child.wait().ok();
            panic!(
                "chromium did not finish within {CHROMIUM_TIMEOUT:?} on {url}; stderr:\n{}",
                std::fs::read_to_string(&err_path).unwrap_or_default()
            );
        }
        std::thread::sleep(Duration::from_millis(100));
    };
    let stderr = std::fs::read_to_string(&err_path).unwrap_or_default();
    assert!(status.success(), "chromium failed ({status}) on {url}; stderr:\n{stderr}");
    std::fs::read_to_string(&out_path).expect("stdout readable")
}

/// Writes the page for `graph` into `dir` and returns its file:// URL.
fn write_page(graph: &SceneGraph, dir: &Path, options: &ViewerOptions) -> String {
    let json = graph.to_json_string(&SaveOptions::default()).expect("serializes");
    let html = viewer_html(&json, options).expect("page");
    let path = dir.join("index.html");
    std::fs::write(&path, html).expect("page written");
    format!("file://{}", path.display())
}

/// The text content of the element `<tag id="id">` in dumped HTML.
fn element_text<'a>(dom: &'a str, tag: &str, id: &str) -> Option<&'a str> {
    let open = format!("<{tag} id=\"{id}\"");
    let start = dom.find(&open)?;
    let rest = &dom[start..];
    let body = &rest[rest.find('>')? + 1..];
    Some(&body[..body.find('<')?])
}

/// The `<body ...>` start tag of dumped HTML.
pub(crate) fn body_tag(dom: &str) -> &str {
    let start = dom.find("<body").expect("a body");
    &dom[start..start + dom[start..].find('>').expect("tag ends")]
}

/// Copies a screenshot (or the page) to `$ZING3D_VIEWER_SHOT_DIR` when it is set.
pub(crate) fn keep_screenshot(path: &Path, name: &str) {
    if let Some(dir) = std::env::var_os("ZING3D_VIEWER_SHOT_DIR") {
        let dir = PathBuf::from(dir);
        std::fs::create_dir_all(&dir).expect("shot dir");
        std::fs::copy(path, dir.join(name)).expect("copies screenshot");
    }
}

fn listed_objects(dom: &str) -> usize {
    element_text(dom, "span", "object-count")
        .unwrap_or_else(|| panic!("no #object-count in the DOM:\n{}", &dom[..dom.len().min(3000)]))
        .trim()
        .parse()
        .expect("#object-count is a number")
}

#[test]
fn page_draws_the_scene_in_headless_chromium() {
    let Some(bin) = chromium_or_skip("page_draws_the_scene_in_headless_chromium") else { return };
    let dir = tempfile::tempdir().expect("tempdir");
    let url = write_page(&flat(), dir.path(), &ViewerOptions::default());
    keep_screenshot(&dir.path().join("index.html"), "viewer-fixture.html");

    // Overlays (HTML labels, legend, hint) off: whatever is not background is WebGL's drawing.
    let shot = dir.path().join("canvas.png");
    run_chromium(&bin, dir.path(), &format!("{url}#overlays=0"), Capture::Screenshot(&shot), &[]);
    keep_screenshot(&shot, "viewer-canvas.png");
    let (share, colours) = canvas_coverage(&shot);
    assert!(share > 0.02, "the canvas looks blank: {share:.4} of its pixels differ from the clear colour");
    assert!(colours > 40, "the canvas has only {colours} distinct colours");
    let img = image::open(&shot).expect("a PNG screenshot").to_rgb8();
    // The panel is drawn too: mostly its own background, the CSS `--panel` colour (not the clear colour,
    // though within canvas_coverage's tolerance of it, so it is compared exactly here), under text and
    // controls in many other colours.
    let mut panel: std::collections::BTreeMap<[u8; 3], usize> = std::collections::BTreeMap::new();
    for y in (0..WINDOW_PX.1).step_by(4) {
        for x in (0..PANEL_WIDTH_PX).step_by(4) {
            *panel.entry(img.get_pixel(x, y).0).or_default() += 1;
        }
    }
    let (background, _) = panel.iter().max_by_key(|(_, n)| **n).expect("panel pixels");
    let near = |a: [u8; 3], b: [u8; 3]| a.iter().zip(b).all(|(&a, b)| a.abs_diff(b) <= 1);
    assert!(near(*background, PANEL_RGB), "the panel's background is {background:?}, not --panel");
    assert!(!near(*background, CLEAR_RGB), "the panel is drawn in the clear colour");
    assert!(panel.len() > 10, "the side panel looks empty: {} colours", panel.len());

    // With overlays and a selection, for people to look at.
    if std::env::var_os("ZING3D_VIEWER_SHOT_DIR").is_some() {
        let full = dir.path().join("full.png");
        run_chromium(&bin, dir.path(), &format!("{url}#select=0"), Capture::Screenshot(&full), &[]);
        keep_screenshot(&full, "viewer.png");
    }
}

#[test]
fn dumped_dom_lists_every_object_and_filters_by_label() {
    let Some(bin) = chromium_or_skip("dumped_dom_lists_every_object_and_filters_by_label") else { return };
    let dir = tempfile::tempdir().expect("tempdir");
    let graph = flat();
    let url = write_page(&graph, dir.path(), &ViewerOptions::default());

    let dom = run_chromium(&bin, dir.path(), &url, Capture::Dom, &[]);
    let body = body_tag(&dom);
    assert!(body.contains("data-ready=\"1\""), "the first frame was never drawn: {body}");
    assert!(body.contains("data-webgl=\"1\""), "WebGL did not start: {body}");
    assert!(!body.contains("data-error"), "the page raised: {body}");
    assert_eq!(listed_objects(&dom), graph.num_objects());
    // The hostile label is shown as text (escaped by the DOM dump), not parsed as markup.
    assert!(dom.contains("spice jar &lt;/script&gt;&lt;!-- &amp; \"x\""), "the label is listed as text");
    assert!(!dom.contains(HOSTILE_LABEL));

    // Filtering: the count is what a label/category substring search gives.
    let term = "chair";
    let expected =
        graph.objects().filter(|(_, n)| n.label().contains(term) || n.category.contains(term)).count();
    assert_eq!(expected, 2);
    let dom = run_chromium(&bin, dir.path(), &format!("{url}#search={term}"), Capture::Dom, &[]);
    assert_eq!(listed_objects(&dom), expected);
    let dom = run_chromium(&bin, dir.path(), &format!("{url}#search=furniture"), Capture::Dom, &[]);
    assert_eq!(listed_objects(&dom), 4, "table, 2 chairs, sofa");
}

#[test]
fn without_webgl_the_page_says_so_and_still_lists_objects() {
    let Some(bin) = chromium_or_skip("without_webgl_the_page_says_so_and_still_lists_objects") else {
        return;
    };
    let dir = tempfile::tempdir().expect("tempdir");
    let graph = flat();
    let url = write_page(&graph, dir.path(), &ViewerOptions::default());
    let dom = run_chromium(&bin, dir.path(), &url, Capture::Dom, &["--disable-webgl", "--disable-3d-apis"]);
    let body = body_tag(&dom);
    assert!(body.contains("data-ready=\"1\"") && body.contains("data-webgl=\"0\""), "{body}");
    assert!(dom.contains("<div id=\"message\">"), "the message is shown (not hidden)");
    assert!(dom.contains("WebGL is not available"), "the message says why");
    assert_eq!(listed_objects(&dom), graph.num_objects());
}

/// Share of the canvas area (right of the panel, a margin off the edges) that is not the clear colour,
/// and the number of distinct colours there (5 bits per channel).
fn canvas_coverage(shot: &Path) -> (f64, usize) {
    let img = image::open(shot).expect("a PNG screenshot").to_rgb8();
    assert_eq!(img.dimensions(), WINDOW_PX, "screenshot size");
    let (mut drawn, mut total) = (0usize, 0usize);
    let mut colours = std::collections::BTreeSet::new();
    for y in 10..WINDOW_PX.1 - 10 {
        for x in PANEL_WIDTH_PX + 10..WINDOW_PX.0 - 10 {
            let p = img.get_pixel(x, y).0;
            total += 1;
            if p.iter().zip(CLEAR_RGB).any(|(&a, b)| a.abs_diff(b) > 24) {
                drawn += 1;
            }
            colours.insert(p.map(|v| v >> 3));
        }
    }
    (drawn as f64 / total as f64, colours.len())
}

#[test]
fn y_up_graph_sets_the_camera_up_and_draws() {
    let Some(bin) = chromium_or_skip("y_up_graph_sets_the_camera_up_and_draws") else { return };
    let dir = tempfile::tempdir().expect("tempdir");
    let graph = flat_with(Up::Y);
    let url = write_page(&graph, dir.path(), &ViewerOptions::default());
    let dom = run_chromium(&bin, dir.path(), &url, Capture::Dom, &[]);
    let body = body_tag(&dom);
    assert!(body.contains("data-ready=\"1\"") && body.contains("data-webgl=\"1\""), "{body}");
    assert!(body.contains("data-camera-up=\"0,1,0\""), "camera up from the graph's world_up: {body}");
    assert_eq!(listed_objects(&dom), graph.num_objects());
    let shot = dir.path().join("y-up.png");
    run_chromium(&bin, dir.path(), &format!("{url}#overlays=0"), Capture::Screenshot(&shot), &[]);
    keep_screenshot(&shot, "viewer-y-up.png");
    let (share, colours) = canvas_coverage(&shot);
    assert!(share > 0.02 && colours > 40, "blank canvas: {share:.3} drawn, {colours} colours");
}

#[test]
fn a_query_result_is_drawn_over_the_graph() {
    let Some(bin) = chromium_or_skip("a_query_result_is_drawn_over_the_graph") else { return };
    let dir = tempfile::tempdir().expect("tempdir");
    let graph = flat();
    let (goal, _) = graph.objects().next().expect("an object");
    let c = graph.object(goal).expect("goal").centroid();
    let query = serde_json::json!({
        "query": "go to it",
        "goal": {"id": goal.0, "label": "x"},
        "kept": [],
        "target": {"position": [c.x + 0.5, c.y, 0.0]},
        "path": [[c.x + 2.0, c.y, 0.0], [c.x + 0.5, c.y, 0.0]],
    });
    let options = ViewerOptions { query: Some(query), ..ViewerOptions::default() };
    let url = write_page(&graph, dir.path(), &options);
    let dom = run_chromium(&bin, dir.path(), &url, Capture::Dom, &[]);
    let body = body_tag(&dom);
    assert!(body.contains("data-ready=\"1\"") && !body.contains("data-error"), "{body}");
    assert!(body.contains(&format!("data-query-goal=\"{}\"", goal.0)), "{body}");
    assert!(body.contains("data-query=\"go to it\""), "{body}");
}

#[test]
fn the_initial_camera_frames_every_object_and_room_of_the_building() {
    // Hardening issue, item 11: the first view stood too close (0.8 of the distance that fits the
    // scene, with the aspect of a viewport not yet sized), so a long building was cut at its ends.
    let Some(bin) = chromium_or_skip("the_initial_camera_frames_every_object_and_room_of_the_building")
    else {
        return;
    };
    let dir = tempfile::tempdir().expect("tempdir");
    let mut long = flat();
    // A garage 25 m down the road: the building is long and low.
    long.insert_room(zing3d_graph::RoomNode::new("garage").with_extent(zing3d_geometry::Aabb::new(
        zing3d_geometry::nalgebra::Point3::new(30.0, 0.0, 0.0),
        zing3d_geometry::nalgebra::Point3::new(34.0, 4.0, 2.6),
    )));
    for (name, graph) in [("flat", flat()), ("long", long)] {
        let page = dir.path().join(name);
        std::fs::create_dir_all(&page).expect("page dir");
        let url = write_page(&graph, &page, &ViewerOptions::default());
        let dom = run_chromium(&bin, &page, &url, Capture::Dom, &[]);
        let body = body_tag(&dom);
        assert!(body.contains("data-ready=\"1\"") && body.contains("data-webgl=\"1\""), "{name}: {body}");
        assert!(
            body.contains("data-framed=\"8/8\""),
            "{name}: not every corner of the scene is in view: {body}"
        );
    }
}

/// The value of the attribute `name` of the `<body>` tag of dumped HTML.
pub(crate) fn body_attribute<'a>(dom: &'a str, name: &str) -> Option<&'a str> {
    let body = body_tag(dom);
    let start = body.find(&format!(" {name}=\""))? + name.len() + 3;
    Some(&body[start..start + body[start..].find('"')?])
}

#[test]
fn room_regions_are_drawn_as_floor_areas_and_doorways_as_bars() {
    let Some(bin) = chromium_or_skip("room_regions_are_drawn_as_floor_areas_and_doorways_as_bars") else {
        return;
    };
    let dir = tempfile::tempdir().expect("tempdir");
    // A building whose garage has only an extent (no region): it keeps the extent box.
    let mut with_garage = flat();
    with_garage.insert_room(zing3d_graph::RoomNode::new("garage").with_extent(zing3d_geometry::Aabb::new(
        zing3d_geometry::nalgebra::Point3::new(10.0, 0.0, 0.0),
        zing3d_geometry::nalgebra::Point3::new(14.0, 4.0, 2.6),
    )));
    for (name, graph, extents) in
        [("z-up", flat(), "0"), ("y-up", flat_with(Up::Y), "0"), ("garage", with_garage, "1")]
    {
        let page = dir.path().join(name);
        std::fs::create_dir_all(&page).expect("page dir");
        let url = write_page(&graph, &page, &ViewerOptions::default());
        let dom = run_chromium(&bin, &page, &url, Capture::Dom, &[]);
        let body = body_tag(&dom);
        assert!(body.contains("data-ready=\"1\"") && body.contains("data-webgl=\"1\""), "{name}: {body}");
        assert!(!body.contains("data-error"), "{name}: the page raised: {body}");
        // Each six-cornered region (the kitchen's cut rectangle, the living room's L) is triangulated
        // into four triangles: a simple polygon of n corners has n - 2.
        assert_eq!(body_attribute(&dom, "data-room-regions"), Some("0:4 1:4"), "{name}: {body}");
        assert_eq!(body_attribute(&dom, "data-room-extents"), Some(extents), "{name}: {body}");
        assert_eq!(body_attribute(&dom, "data-doorways"), Some("1"), "{name}: {body}");
        assert!(dom.contains("doorway 0.9 m: kitchen - living room"), "{name}: the doorway's label");
        assert!(body.contains("data-framed=\"8/8\""), "{name}: the first view frames it all: {body}");
        if name == "y-up" {
            let shot = page.join("regions.png");
            run_chromium(&bin, &page, &format!("{url}#overlays=0"), Capture::Screenshot(&shot), &[]);
            keep_screenshot(&shot, "viewer-regions-y-up.png");
        }
    }
}

/// The page of `graph` with `floor` set on each room of the embedded model (rooms in id order), as a
/// floor layer will set it.
fn page_with_floors(graph: &SceneGraph, floors: &[u32]) -> String {
    let json = graph.to_json_string(&SaveOptions::default()).expect("serializes");
    let html = viewer_html(&json, &ViewerOptions::default()).expect("page");
    let open = r#"<script type="application/json" id="zing3d-model">"#;
    let start = html.find(open).expect("model script") + open.len();
    let end = start + html[start..].find("</script>").expect("model ends");
    let mut model: serde_json::Value = serde_json::from_str(&html[start..end]).expect("model JSON");
    for (room, floor) in model["rooms"].as_array_mut().expect("rooms").iter_mut().zip(floors) {
        room["floor"] = (*floor).into();
    }
    let text = serde_json::to_string(&model).expect("JSON").replace('<', "\\u003c").replace('>', "\\u003e");
    format!("{}{text}{}", &html[..start], &html[end..])
}

#[test]
fn a_floor_selector_shows_one_floor_when_rooms_carry_floors() {
    let Some(bin) = chromium_or_skip("a_floor_selector_shows_one_floor_when_rooms_carry_floors") else {
        return;
    };
    let dir = tempfile::tempdir().expect("tempdir");
    let graph = flat();
    // Without floors in the model there is no selector.
    let url = write_page(&graph, dir.path(), &ViewerOptions::default());
    let dom = run_chromium(&bin, dir.path(), &url, Capture::Dom, &[]);
    assert_eq!(body_attribute(&dom, "data-floors"), Some("0"));
    assert!(dom.contains(r#"<div id="floor-row" hidden="">"#), "the selector is hidden");
    // The kitchen on floor 0, the living room on floor 1.
    let path = dir.path().join("floors.html");
    std::fs::write(&path, page_with_floors(&graph, &[0, 1])).expect("page written");
    let url = format!("file://{}", path.display());
    let dom = run_chromium(&bin, dir.path(), &url, Capture::Dom, &[]);
    assert_eq!(body_attribute(&dom, "data-floors"), Some("2"), "{}", body_tag(&dom));
    assert!(dom.contains(r#"<div id="floor-row">"#), "the selector is shown");
    assert!(dom.contains(">Floor 1</option>"));
    assert_eq!(listed_objects(&dom), graph.num_objects(), "all floors at first");
    let points = |dom: &str| -> usize {
        body_attribute(dom, "data-cloud-points").and_then(|n| n.parse().ok()).expect("cloud points counted")
    };
    let all = points(&dom);
    let dom = run_chromium(&bin, dir.path(), &format!("{url}#floor=1"), Capture::Dom, &[]);
    let body = body_tag(&dom);
    assert!(body.contains("data-ready=\"1\"") && !body.contains("data-error"), "{body}");
    assert_eq!(body_attribute(&dom, "data-floor"), Some("1"));
    // The living room's four objects and the box in no room (on every floor).
    assert_eq!(listed_objects(&dom), 5);
    // The cloud shows the points of the floor's objects only: each floor fewer than all, and the two
    // together all of them (an object in no room, on both, would count twice).
    let upstairs = points(&dom);
    let dom = run_chromium(&bin, dir.path(), &format!("{url}#floor=0"), Capture::Dom, &[]);
    let downstairs = points(&dom);
    assert!(
        upstairs > 0 && downstairs > 0 && upstairs < all && downstairs < all,
        "{upstairs} {downstairs} {all}"
    );
    assert!(upstairs + downstairs >= all, "{upstairs} {downstairs} {all}");
}

#[test]
fn a_doorway_and_a_room_show_their_cards_when_selected() {
    let Some(bin) = chromium_or_skip("a_doorway_and_a_room_show_their_cards_when_selected") else { return };
    let dir = tempfile::tempdir().expect("tempdir");
    let json = flat().to_json_string(&SaveOptions::default()).expect("serializes");
    let html = viewer_html(&json, &ViewerOptions::default()).expect("page");
    // Once the page is ready, select through its test hook (`window.zing3dViewer`) and keep the
    // inspector's text on <body>.
    let probe = r#"<script type="module">
(async () => {
  while (document.body.dataset.ready !== '1') await new Promise((r) => setTimeout(r, 100));
  const v = window.zing3dViewer;
  v.select({ kind: 'doorway', id: 0 }, { focus: true });
  document.body.dataset.doorwayCard = document.getElementById('inspector').textContent;
  v.select({ kind: 'room', id: 1 });
  document.body.dataset.roomCard = document.getElementById('inspector').textContent;
})().catch((e) => { document.body.dataset.probeError = String(e); });
</script></body>"#;
    let path = dir.path().join("index.html");
    std::fs::write(&path, html.replacen("</body>", probe, 1)).expect("page written");
    let dom = run_chromium(&bin, dir.path(), &format!("file://{}", path.display()), Capture::Dom, &[]);
    let body = body_tag(&dom);
    assert!(!body.contains("data-probe-error") && !body.contains("data-error"), "{body}");
    let doorway = body_attribute(&dom, "data-doorway-card").expect("the doorway's card");
    assert!(doorway.contains("kitchen – living room") && doorway.contains("Width0.90 m"), "{doorway}");
    let room = body_attribute(&dom, "data-room-card").expect("the room's card");
    assert!(room.contains("Floor area20.4 m²") && room.contains("6 corners"), "{room}");
    assert!(room.contains("kitchen · 1 traversal · doorway 0.90 m"), "{room}");
}

#[test]
fn an_object_marked_removed_is_a_ghost_with_its_state_in_its_card() {
    let Some(bin) = chromium_or_skip("an_object_marked_removed_is_a_ghost_with_its_state_in_its_card") else {
        return;
    };
    let dir = tempfile::tempdir().expect("tempdir");
    let mut g = flat();
    let (id, _) = g.objects().next().expect("an object");
    let seen = |visit, frame_index| zing3d_graph::Sighting { visit, frame_index, timestamp_s: None };
    g.object_mut(id).expect("x").note_seen(seen(1, 12));
    g.set_removed(id, Some(seen(2, 40))).expect("known");
    // It moved: another node is it at its new place (an arrow from the ghost to it).
    let there = g.objects().map(|(o, _)| o).find(|&o| o != id).expect("a second object");
    g.link_move(id, there, seen(2, 40)).expect("linked");
    let json = g.to_json_string(&SaveOptions::default()).expect("serializes");
    let html = viewer_html(&json, &ViewerOptions::default()).expect("page");
    let probe = format!(
        r#"<script type="module">
(async () => {{
  while (document.body.dataset.ready !== '1') await new Promise((r) => setTimeout(r, 100));
  window.zing3dViewer.select({{ kind: 'object', id: {} }});
  document.body.dataset.objectCard = document.getElementById('inspector').textContent;
  document.body.dataset.historyEnabled = String(!document.getElementById('show-history').disabled);
  window.zing3dViewer.select({{ kind: 'object', id: {} }});
  document.body.dataset.movedCard = document.getElementById('inspector').textContent;
  document.body.dataset.legend = document.getElementById('legend').textContent;
}})().catch((e) => {{ document.body.dataset.probeError = String(e); }});
</script></body>"#,
        id.0, there.0
    );
    let path = dir.path().join("index.html");
    std::fs::write(&path, html.replacen("</body>", &probe, 1)).expect("page written");
    let dom = run_chromium(&bin, dir.path(), &format!("file://{}", path.display()), Capture::Dom, &[]);
    let body = body_tag(&dom);
    assert!(!body.contains("data-probe-error") && !body.contains("data-error"), "{body}");
    assert_eq!(body_attribute(&dom, "data-removed-objects"), Some("1"), "{body}");
    assert_eq!(body_attribute(&dom, "data-moves"), Some("1"), "one move arrow: {body}");
    let moved = body_attribute(&dom, "data-moved-card").expect("the new place's card");
    assert!(moved.contains(&format!("moved here from object {}", id.0)), "{moved}");
    assert_eq!(body_attribute(&dom, "data-history-enabled"), Some("true"), "{body}");
    let legend = body_attribute(&dom, "data-legend").expect("the legend");
    assert!(
        legend.contains("moved: old place to new") && legend.contains("removed objects ghosted"),
        "{legend}"
    );
    let card = body_attribute(&dom, "data-object-card").expect("the object's card");
    assert!(card.contains("removed: seen through in visit 2, frame 40"), "{card}");
    assert!(card.contains(&format!("moved to object {}", there.0)), "{card}");
    assert!(card.contains("visit 1 frame 12 to visit 1 frame 12"), "{card}");
    // The object tree strikes it through.
    assert!(dom.contains(" removed\""), "no removed row in the tree");
}
