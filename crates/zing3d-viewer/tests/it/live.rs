//! The live page and the view models a server sends it: a graph that grows, then merges and loses
//! objects, as a session's versions do. `ZING3D_VIEWER_SHOT_DIR=dir` keeps `live.html` and the models
//! (`model-v1.json` ...) there, for a look in a browser against a mock server.

use zing3d_graph::{ObjectId, SceneGraph};
use zing3d_viewer::{LiveViewerOptions, VIEW_MODEL_FORMAT, ViewerOptions, live_viewer_html, view_model_json};

use crate::fixture::flat;

/// Three versions of the fixture flat: its kitchen furniture (4 objects), all of it (11), then the
/// second chair merged into the first and the box removed (9).
fn versions() -> Vec<SceneGraph> {
    let early = {
        let mut g = flat();
        for id in 4..=10 {
            g.remove_object(ObjectId(id)).expect("fixture object");
        }
        g
    };
    let late = {
        let mut g = flat();
        g.merge_objects(ObjectId(1), ObjectId(2)).expect("both chairs exist");
        g.remove_object(ObjectId(10)).expect("the box exists");
        g
    };
    vec![early, flat(), late]
}

#[test]
fn view_models_of_a_growing_session() {
    let options = ViewerOptions { max_cloud_points: 20_000, ..ViewerOptions::default() };
    let mut counts = Vec::new();
    for (i, graph) in versions().iter().enumerate() {
        let json = view_model_json(graph, &options).expect("model");
        let model: serde_json::Value = serde_json::from_str(&json).expect("JSON");
        assert_eq!(model["format"], VIEW_MODEL_FORMAT);
        let ids: Vec<u64> =
            model["objects"].as_array().expect("objects").iter().filter_map(|o| o["id"].as_u64()).collect();
        counts.push(ids.len());
        if let Some(dir) = std::env::var_os("ZING3D_VIEWER_SHOT_DIR") {
            std::fs::create_dir_all(&dir).expect("shot dir");
            std::fs::write(std::path::Path::new(&dir).join(format!("model-v{}.json", i + 1)), &json)
                .expect("model written");
        }
    }
    assert_eq!(counts, [4, 11, 9]);

    let page = live_viewer_html(&LiveViewerOptions::default()).expect("live page");
    assert!(page.contains(r#"data-live="1""#) && page.contains(r#"id="live-version""#));
    if let Some(dir) = std::env::var_os("ZING3D_VIEWER_SHOT_DIR") {
        std::fs::write(std::path::Path::new(&dir).join("live.html"), &page).expect("page written");
    }
}
