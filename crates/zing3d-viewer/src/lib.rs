//! The zing3d viewer: a 3D scene graph turned into **one self-contained HTML page** that opens from
//! `file://` with no network and no server.
//!
//! # Concepts
//! - **Input.** The `graph.json` written by `zing3d-graph` (format `zing3d-scene-graph`, version 1), as
//!   text ([`viewer_html`]), or a [`SceneGraph`] already in memory ([`viewer_html_from_graph`]). Text is
//!   loaded with [`SceneGraph::from_json_str`], so the format header and every reference are checked;
//!   anything else is a [`ViewerError::NotASceneGraph`].
//! - **View model.** What the page needs, extracted in Rust: rooms (colour, extent corners, region of
//!   floor with its centroid, members, adjacency), doorways (the two rooms, position, width, the bar
//!   across the opening, a label), objects (label, category, room, descriptions, votes, sources, observations, confidence,
//!   centroid, box corners and size: the gravity box when there is one, else the axis-aligned box),
//!   relations (predicates with support and check status, distances), and optionally the objects' clouds
//!   fused and subsampled to [`ViewerOptions::max_cloud_points`] (deterministically: evenly spaced
//!   indices). It is embedded as JSON in the page, escaped so that no label can close the script.
//! - **Page.** three.js 0.187.0 ([`THREE_VERSION`], MIT, vendored with its licence) draws the scene with
//!   the world's up axis from the graph (rooms as their regions of floor, else their extents; doorways
//!   as bars across the opening); a side panel lists building -> rooms -> objects with counts and
//!   a search box; clicking shows an object's details. The page exposes its state for tests:
//!   `<span id="object-count">` holds the number of objects listed, and `document.body.dataset.ready`
//!   becomes `"1"` once the first frame is drawn (`data-webgl` says whether WebGL was available; without
//!   it the page shows a message and the panel still works). `docs/viewer.md` describes the page.
//! - **Live mode.** [`live_viewer_html`] gives the same page with an empty model, for `zing3d serve`:
//!   it loads a session's view model from the server ([`view_model_json`] is what the server sends),
//!   follows the session's event stream and updates the scene in place, and has a query box. The page
//!   still inlines everything; only its data comes over HTTP. Markers for tests: `data-live-version`
//!   (the model version shown), `data-live-state`, `#live-progress`, `data-query-goal`
//!   (`docs/viewer.md`, "Live mode").
//!
//! This crate does no IO: callers write the returned string (e.g. to `index.html`) or serve it.
//!
//! # Implementation
//! `model.rs` builds the view model, `page.rs` fills `assets/viewer.html` with the style sheet, the app
//! (the files of `assets/app/` joined in a fixed order into one ES module), three.js and the model (and,
//! for a live page, the live panel `assets/viewer-live.html` and `data-live` attributes on `<body>`). An
//! ES module cannot be loaded from `file://` with `src=`, so three.js sits in a `type="text/plain"`
//! script and the app imports it from a blob URL.
//!
//! ```
//! use nalgebra::Point3;
//! use zing3d_geometry::Aabb;
//! use zing3d_graph::{ObjectGeometry, ObjectNode, RoomNode, SaveOptions, SceneGraph};
//! use zing3d_viewer::{ViewerOptions, viewer_html};
//!
//! let mut graph = SceneGraph::default();
//! let kitchen = graph.insert_room(RoomNode::new("kitchen"));
//! let b = Aabb::new(Point3::new(0.0, 0.0, 0.0), Point3::new(1.0, 1.0, 0.8));
//! let table = graph.insert_object(ObjectNode::new("table", ObjectGeometry::from_aabb(b)));
//! graph.set_object_room(table, Some(kitchen))?;
//! let graph_json = graph.to_json_string(&SaveOptions::default())?;
//!
//! let options = ViewerOptions { title: Some("My flat".into()), ..ViewerOptions::default() };
//! let html = viewer_html(&graph_json, &options)?; // write it to index.html
//! assert!(html.starts_with("<!doctype html>") && html.contains("<title>My flat</title>"));
//! assert!(viewer_html("{\"format\": \"something else\"}", &options).is_err());
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```
#![deny(missing_docs)]

mod error;
mod markers;
mod model;
mod page;

#[cfg(test)]
mod fixtures;

pub use error::{Result, ViewerError};
pub use markers::{MarkerOptions, marker_scene, ros_markers};
pub use model::{MAX_LISTED_OBSERVATIONS, VIEW_MODEL_FORMAT, VIEW_MODEL_VERSION};
use zing3d_graph::SceneGraph;

/// The three.js release inlined into every page.
pub const THREE_VERSION: &str = "0.187.0";
/// Default of [`ViewerOptions::max_cloud_points`].
pub const DEFAULT_MAX_CLOUD_POINTS: usize = 200_000;
/// The largest [`ViewerOptions::max_cloud_points`] accepted (about 64 MB of page).
pub const MAX_CLOUD_POINTS_LIMIT: usize = 4_000_000;

/// The page title when neither the options nor the graph give one.
const DEFAULT_TITLE: &str = "zing3d scene graph";

/// How to build the page.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ViewerOptions {
    /// The page title; `None` uses the building's name (or "zing3d scene graph" when it has none).
    pub title: Option<String>,
    /// Embed the objects' clouds as one fused point cloud (toggled by a checkbox in the page). Ignored
    /// when the graph was saved without clouds. Default true.
    pub include_clouds: bool,
    /// Most cloud points embedded; larger clouds are subsampled to evenly spaced points (the same ones on
    /// every run). Each point costs about 20 bytes of page. Default [`DEFAULT_MAX_CLOUD_POINTS`].
    pub max_cloud_points: usize,
    /// A query result to show over the graph (the JSON of `zing3d query --json`: its goal, kept
    /// objects, target and path are highlighted).
    pub query: Option<serde_json::Value>,
}

impl Default for ViewerOptions {
    fn default() -> Self {
        Self { title: None, include_clouds: true, max_cloud_points: DEFAULT_MAX_CLOUD_POINTS, query: None }
    }
}

impl ViewerOptions {
    /// Checks the options: `max_cloud_points` at most [`MAX_CLOUD_POINTS_LIMIT`].
    pub fn validate(&self) -> Result<()> {
        if let Some(q) = &self.query
            && !q.get("goal").is_some_and(|g| g.get("id").is_some_and(serde_json::Value::is_u64))
        {
            return Err(ViewerError::Options(
                "the query result has no goal id (is it `zing3d query --json`?)".into(),
            ));
        }
        if self.max_cloud_points > MAX_CLOUD_POINTS_LIMIT {
            return Err(ViewerError::Options(format!(
                "max_cloud_points is {}, at most {MAX_CLOUD_POINTS_LIMIT} is allowed",
                self.max_cloud_points
            )));
        }
        Ok(())
    }

    fn title_for(&self, graph: &SceneGraph) -> String {
        match &self.title {
            Some(t) if !t.trim().is_empty() => t.trim().to_owned(),
            _ if !graph.building().name.trim().is_empty() => graph.building().name.trim().to_owned(),
            _ => DEFAULT_TITLE.to_owned(),
        }
    }
}

/// The viewer page for a scene graph given as the text of its `graph.json`.
///
/// Fails with [`ViewerError::NotASceneGraph`] when the text is not JSON or not a zing3d scene graph,
/// [`ViewerError::Graph`] when it is one this build cannot read, [`ViewerError::Options`] on bad options.
pub fn viewer_html(graph_json: &str, options: &ViewerOptions) -> Result<String> {
    options.validate()?;
    let graph = SceneGraph::from_json_str(graph_json)?;
    viewer_html_from_graph(&graph, options)
}

/// The viewer page for a scene graph in memory (what a pipeline holds after a build).
pub fn viewer_html_from_graph(graph: &SceneGraph, options: &ViewerOptions) -> Result<String> {
    let json = view_model_json(graph, options)?;
    Ok(page::render_page(&options.title_for(graph), &json, page::PageMode::Static))
}

/// The view model of a scene graph as JSON text: exactly the data [`viewer_html_from_graph`] embeds in its
/// page (format [`VIEW_MODEL_FORMAT`], version [`VIEW_MODEL_VERSION`], the query result included when
/// [`ViewerOptions::query`] is set), so a server can send it to a [live page](live_viewer_html).
///
/// The text is compact JSON as serde writes it; the page embeds it with `<`, `>`, `&`, U+2028 and U+2029
/// written as `\u` escapes, which decode to the same value.
pub fn view_model_json(graph: &SceneGraph, options: &ViewerOptions) -> Result<String> {
    options.validate()?;
    let mut model = model::build_view_model(
        graph,
        &model::ModelOptions {
            include_clouds: options.include_clouds,
            max_cloud_points: options.max_cloud_points,
        },
    );
    model.query = options.query.clone();
    Ok(serde_json::to_string(&model)?)
}

/// How to build the live page ([`live_viewer_html`]).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct LiveViewerOptions {
    /// The page title; `None` shows the building's name of the session's graph once it is loaded.
    pub title: Option<String>,
    /// Base URL of the zing3d HTTP API the page talks to: a path on the page's own server (e.g.
    /// `/api/v1`) or an absolute URL, without a trailing slash (one is dropped). Default
    /// [`DEFAULT_API_BASE`].
    pub api_base: String,
}

/// Default of [`LiveViewerOptions::api_base`].
pub const DEFAULT_API_BASE: &str = "/api/v1";

impl Default for LiveViewerOptions {
    fn default() -> Self {
        Self { title: None, api_base: DEFAULT_API_BASE.to_owned() }
    }
}

impl LiveViewerOptions {
    /// Checks the options: `api_base` holds no whitespace or control characters.
    pub fn validate(&self) -> Result<()> {
        if self.api_base.chars().any(|c| c.is_whitespace() || c.is_control()) {
            return Err(ViewerError::Options(format!(
                "api_base {:?} contains whitespace or control characters",
                self.api_base
            )));
        }
        Ok(())
    }
}

/// The viewer page in **live mode**: the same app and look as [`viewer_html_from_graph`]'s page, with an
/// empty model, that loads a session's graph from a zing3d server and follows its changes.
///
/// The page picks the session named by `?session=ID` in its URL, else the newest of
/// `GET {api_base}/sessions` (waiting for one when there is none); loads
/// `GET {api_base}/sessions/{id}/view-model` (`{"version", "model"}`, the model as [`view_model_json`]
/// writes it); follows `GET {api_base}/sessions/{id}/events?since=V` (Server-Sent Events `change` and
/// `progress`), refetching the model on each change and updating the scene in place; and asks
/// `POST {api_base}/sessions/{id}/query` from its query box. `#token=T` in the URL is sent as
/// `Authorization: Bearer T` (and as `access_token=T` on the event stream). Everything is inlined as in
/// the static page: no CDN. `docs/viewer.md` describes the page's markers for tests.
pub fn live_viewer_html(options: &LiveViewerOptions) -> Result<String> {
    options.validate()?;
    let empty = ViewerOptions { include_clouds: false, ..ViewerOptions::default() };
    let json = view_model_json(&SceneGraph::default(), &empty)?;
    let title = match &options.title {
        Some(t) if !t.trim().is_empty() => Some(t.trim()),
        _ => None,
    };
    let mode = page::PageMode::Live {
        api_base: options.api_base.trim_end_matches('/'),
        fixed_title: title.is_some(),
    };
    Ok(page::render_page(title.unwrap_or(DEFAULT_TITLE), &json, mode))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::fixtures::fixture_graph;
    use zing3d_graph::SaveOptions;

    /// The model JSON embedded in a page, decoded.
    fn embedded_model(html: &str) -> serde_json::Value {
        let start = html.find(r#"<script type="application/json" id="zing3d-model">"#).expect("model script");
        let body = &html[start..];
        let body = &body[body.find('>').expect("tag end") + 1..];
        let end = body.find("</script>").expect("model script closes");
        serde_json::from_str(&body[..end]).expect("embedded model is JSON")
    }

    #[test]
    fn a_query_result_is_embedded_for_highlighting() {
        let g = fixture_graph();
        let q = serde_json::json!({"query": "go to the jar", "goal": {"id": 1, "label": "jar"},
            "kept": [{"id": 2, "label": "shelf", "reason": "related"}], "path": [[0.0, 0.0, 0.0], [1.0, 0.0, 0.0]]});
        let options = ViewerOptions { query: Some(q.clone()), ..Default::default() };
        let html = viewer_html_from_graph(&g, &options).expect("page");
        assert_eq!(embedded_model(&html)["query"], q);
        assert!(
            embedded_model(&viewer_html_from_graph(&g, &ViewerOptions::default()).unwrap())
                .get("query")
                .is_none()
        );
        let bad = ViewerOptions { query: Some(serde_json::json!({"kept": []})), ..Default::default() };
        assert!(viewer_html_from_graph(&g, &bad).is_err());
    }

    #[test]
    fn page_embeds_every_object_and_survives_hostile_labels() {
        let g = fixture_graph();
        let json = g.to_json_string(&SaveOptions::default()).expect("serializes");
        let html = viewer_html(&json, &ViewerOptions::default()).expect("page");
        let model = embedded_model(&html);
        assert_eq!(model["format"], VIEW_MODEL_FORMAT);
        assert_eq!(model["objects"].as_array().map(Vec::len), Some(g.num_objects()));
        assert_eq!(model["stats"]["objects"], g.num_objects());
        // The label that tries to close the script comes back intact from the embedded JSON...
        let labels: Vec<&str> =
            model["objects"].as_array().expect("array").iter().filter_map(|o| o["label"].as_str()).collect();
        assert!(labels.contains(&"jar </script><!-- & \"spice\""), "{labels:?}");
        // ...and appears nowhere raw: exactly the page's own closing tags are there.
        assert!(!html.contains("jar </script>"));
        assert_eq!(html.matches("</script>").count(), 3, "model, three.js, app");
        assert_eq!(html.matches("<!--").count(), 0);
        assert!(html.contains("<title>test flat</title>"), "title defaults to the building name");
        // The same graph gives the same page.
        assert_eq!(viewer_html(&json, &ViewerOptions::default()).expect("page"), html);
        assert_eq!(viewer_html_from_graph(&g, &ViewerOptions::default()).expect("page"), html);
    }

    #[test]
    fn view_model_json_is_what_the_page_embeds() {
        let g = fixture_graph();
        let q = serde_json::json!({"query": "the jar", "goal": {"id": 1, "label": "jar"}, "kept": []});
        for options in [ViewerOptions::default(), ViewerOptions { query: Some(q), ..Default::default() }] {
            let json = view_model_json(&g, &options).expect("model");
            let html = viewer_html_from_graph(&g, &options).expect("page");
            // Byte for byte, once made safe for the script element...
            let embedded = format!(
                r#"<script type="application/json" id="zing3d-model">{}</script>"#,
                page::json_for_script(&json)
            );
            assert!(html.contains(&embedded));
            // ...and the same value (the hostile label needs the escapes, so the texts differ).
            assert_ne!(json, page::json_for_script(&json));
            let value: serde_json::Value = serde_json::from_str(&json).expect("JSON");
            assert_eq!(value, embedded_model(&html));
            assert_eq!(value["format"], VIEW_MODEL_FORMAT);
            assert_eq!(value["query"], options.query.clone().unwrap_or(serde_json::Value::Null));
        }
        let bad = ViewerOptions { max_cloud_points: MAX_CLOUD_POINTS_LIMIT + 1, ..Default::default() };
        assert!(matches!(view_model_json(&g, &bad), Err(ViewerError::Options(_))));
    }

    #[test]
    fn live_page_has_the_live_markers_and_an_empty_model() {
        let html = live_viewer_html(&LiveViewerOptions::default()).expect("live page");
        assert!(html.starts_with("<!doctype html>"));
        assert!(
            html.contains(
                r#"<body data-ready="0" data-webgl="unknown" data-live="1" data-live-api="/api/v1">"#
            ),
            "live mode and the API base on <body>"
        );
        for id in [
            "live",
            "live-version",
            "live-progress",
            "live-state",
            "live-session",
            "query-form",
            "query-input",
        ] {
            assert_eq!(html.matches(&format!(r#"id="{id}""#)).count(), 1, "one #{id}");
        }
        // The same app, look and library as the static page; still three scripts, nothing fetched.
        assert!(html.contains(page::APP) && html.contains(page::STYLE) && html.contains(page::THREE_JS));
        assert_eq!(html.matches("</script>").count(), 3, "model, three.js, app");
        assert!(!html.contains("src=\"http") && !html.contains("href=\"http"), "no CDN");
        // No graph: an empty model, and the default title until the session's graph is loaded.
        let model = embedded_model(&html);
        assert_eq!(model["format"], VIEW_MODEL_FORMAT);
        for field in ["objects", "rooms", "relations"] {
            assert_eq!(model[field].as_array().map(Vec::len), Some(0), "{field}");
        }
        assert!(model["cloud"].is_null() && model.get("query").is_none());
        assert!(html.contains("<title>zing3d scene graph</title>") && !html.contains("data-live-title"));
        // The static page has none of it (in its markup: the app's script names the markers).
        let static_page = viewer_html_from_graph(&fixture_graph(), &ViewerOptions::default()).expect("page");
        let markup = &static_page[..static_page.find("<script").expect("scripts")];
        for marker in ["data-live", r#"id="live"#, r#"id="query-form""#] {
            assert!(!markup.contains(marker), "{marker} in the static page");
        }
    }

    #[test]
    fn live_options_title_and_api_base() {
        let o = LiveViewerOptions {
            title: Some(" Lab <2> ".into()),
            api_base: "http://robot:8080/api/v1/".into(),
        };
        let html = live_viewer_html(&o).expect("live page");
        assert!(html.contains("<title>Lab &lt;2&gt;</title>"));
        assert!(
            html.contains(r#"data-live-api="http://robot:8080/api/v1" data-live-title="fixed">"#),
            "slash dropped"
        );
        let quoted = LiveViewerOptions { api_base: "/a\"b".into(), ..Default::default() };
        assert!(live_viewer_html(&quoted).expect("page").contains(r#"data-live-api="/a&quot;b""#));
        for bad in ["/api v1", "/api\n", "\t"] {
            let o = LiveViewerOptions { api_base: bad.into(), ..Default::default() };
            assert!(matches!(live_viewer_html(&o), Err(ViewerError::Options(_))), "{bad:?}");
        }
        assert_eq!(LiveViewerOptions::default().api_base, DEFAULT_API_BASE);
        // The same options give the same page.
        assert_eq!(live_viewer_html(&o).expect("page"), html);
    }

    #[test]
    fn input_must_be_a_zing3d_graph() {
        let o = ViewerOptions::default();
        let e = viewer_html("{\"format\": \"gltf\", \"version\": 1}", &o).expect_err("wrong format");
        assert!(matches!(e, ViewerError::NotASceneGraph { .. }), "{e:?}");
        assert!(
            e.to_string().contains("not a zing3d scene graph") && e.to_string().contains("\"gltf\""),
            "{e}"
        );
        let e = viewer_html("<html>", &o).expect_err("not JSON");
        assert!(
            matches!(e, ViewerError::NotASceneGraph { .. }) && e.to_string().contains("not valid JSON"),
            "{e}"
        );
        let e = viewer_html("[]", &o).expect_err("no format");
        assert!(e.to_string().contains("no \"format\" field"), "{e}");
        let future = r#"{"format": "zing3d-scene-graph", "version": 9}"#;
        let e = viewer_html(future, &o).expect_err("future version");
        assert!(matches!(e, ViewerError::Graph(_)) && e.to_string().contains("version"), "{e}");
        let too_many = ViewerOptions { max_cloud_points: MAX_CLOUD_POINTS_LIMIT + 1, ..o };
        assert!(matches!(too_many.validate(), Err(ViewerError::Options(_))));
    }

    #[test]
    fn clouds_are_optional_and_capped() {
        let g = fixture_graph();
        let with = |include_clouds, max_cloud_points| {
            let o = ViewerOptions { include_clouds, max_cloud_points, ..ViewerOptions::default() };
            embedded_model(&viewer_html_from_graph(&g, &o).expect("page"))
        };
        assert_eq!(with(true, 100)["cloud"]["num_points"], 100);
        assert!(with(false, 100)["cloud"].is_null());
        assert!(with(true, 0)["cloud"].is_null());
        // A graph saved without clouds has nothing to show.
        let bare = g.to_json_string(&SaveOptions { include_clouds: false, pretty: false }).expect("x");
        let html = viewer_html(&bare, &ViewerOptions::default()).expect("page");
        assert!(embedded_model(&html)["cloud"].is_null());
    }

    #[test]
    fn title_falls_back_and_is_escaped() {
        let mut g = fixture_graph();
        let titled = ViewerOptions { title: Some("<Flat> & co".into()), ..ViewerOptions::default() };
        let html = viewer_html_from_graph(&g, &titled).expect("page");
        assert!(html.contains("<title>&lt;Flat&gt; &amp; co</title>"));
        g.building_mut().name.clear();
        let html = viewer_html_from_graph(&g, &ViewerOptions::default()).expect("page");
        assert!(html.contains("<title>zing3d scene graph</title>"));
    }
}
