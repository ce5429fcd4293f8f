//! The zing3d viewer: a 3D scene graph turned into **one self-contained HTML page** that opens from
//! `file://` with no network and no server.
//!
//! # Concepts
//! - **Input.** The `graph.json` written by `zing3d-graph` (format `zing3d-scene-graph`, version 1), as
//!   text ([`viewer_html`]), or a [`SceneGraph`] already in memory ([`viewer_html_from_graph`]). Text is
//!   loaded with [`SceneGraph::from_json_str`], so the format header and every reference are checked;
//!   anything else is a [`ViewerError::NotASceneGraph`].
//! - **View model.** What the page needs, extracted in Rust: rooms (colour, extent corners, members,
//!   adjacency), objects (label, category, room, descriptions, votes, sources, observations, confidence,
//!   centroid, box corners and size: the gravity box when there is one, else the axis-aligned box),
//!   relations (predicates with support and check status, distances), and optionally the objects' clouds
//!   fused and subsampled to [`ViewerOptions::max_cloud_points`] (deterministically: evenly spaced
//!   indices). It is embedded as JSON in the page, escaped so that no label can close the script.
//! - **Page.** three.js 0.187.0 ([`THREE_VERSION`], MIT, vendored with its licence) draws the scene with
//!   the world's up axis from the graph; a side panel lists building -> rooms -> objects with counts and
//!   a search box; clicking shows an object's details. The page exposes its state for tests:
//!   `<span id="object-count">` holds the number of objects listed, and `document.body.dataset.ready`
//!   becomes `"1"` once the first frame is drawn (`data-webgl` says whether WebGL was available; without
//!   it the page shows a message and the panel still works). `docs/viewer.md` describes the page.
//!
//! This crate does no IO: callers write the returned string (e.g. to `index.html`).
//!
//! # Implementation
//! `model.rs` builds the view model, `page.rs` fills `assets/viewer.html` with the style sheet, the app
//! (`assets/viewer.js`, an ES module), three.js and the model. An ES module cannot be loaded from
//! `file://` with `src=`, so three.js sits in a `type="text/plain"` script and the app imports it from a
//! blob URL.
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
mod model;
mod page;

#[cfg(test)]
mod fixtures;

pub use error::{Result, ViewerError};
pub use model::{MAX_LISTED_OBSERVATIONS, VIEW_MODEL_FORMAT, VIEW_MODEL_VERSION};
use zing3d_graph::SceneGraph;

/// The three.js release inlined into every page.
pub const THREE_VERSION: &str = "0.187.0";
/// Default of [`ViewerOptions::max_cloud_points`].
pub const DEFAULT_MAX_CLOUD_POINTS: usize = 200_000;
/// The largest [`ViewerOptions::max_cloud_points`] accepted (about 64 MB of page).
pub const MAX_CLOUD_POINTS_LIMIT: usize = 4_000_000;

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
            _ => "zing3d scene graph".to_owned(),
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
    options.validate()?;
    let model = model::build_view_model(
        graph,
        &model::ModelOptions {
            include_clouds: options.include_clouds,
            max_cloud_points: options.max_cloud_points,
        },
    );
    let mut model = model;
    model.query = options.query.clone();
    let json = serde_json::to_string(&model)?;
    Ok(page::render_page(&options.title_for(graph), &json))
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
