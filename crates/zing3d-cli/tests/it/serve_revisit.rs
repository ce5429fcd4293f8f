//! `zing3d serve` maps a revisit: a dataset session continues a finished one (`"continues"`), and the
//! net change of the second visit carries the scene's changes (objects marked removed, moves linked,
//! objects added) as the `change` events do. A synthetic house with `zing3d synth --revisit` and the
//! simulated VLM.

use std::net::SocketAddr;

use serde_json::{Value, json};

use crate::serve::{json_of, wait_done};
use crate::serve_client::Server;

#[test]
fn a_session_continuing_another_reports_what_changed_in_the_scene() {
    let tmp = tempfile::tempdir().unwrap();
    let data = tmp.path().join("house");
    let synth = std::process::Command::new(env!("CARGO_BIN_EXE_zing3d"))
        .args([
            "synth",
            "--seed",
            "5",
            "--rooms",
            "3",
            "--frames",
            "90",
            "--size",
            "320x240",
            "--revisit",
            "4",
        ])
        .arg("--out")
        .arg(&data)
        .output()
        .unwrap();
    assert!(synth.status.success(), "{}", String::from_utf8_lossy(&synth.stderr));
    let store = tmp.path().join("store");
    let server = Server::start(&[
        "--store",
        store.to_str().unwrap(),
        "--vlm",
        "sim",
        "--datasets",
        data.to_str().unwrap(),
    ]);
    let addr: SocketAddr = server.addr.parse().unwrap();
    let create = |body: Value| {
        let (status, v) = json_of(addr, "POST", "/api/v1/sessions", &body);
        assert_eq!(status, 201, "{v}\n{}", server.log());
        v["id"].as_str().unwrap().to_owned()
    };
    let first = create(json!({"dataset": "visit1", "chunk_size": 10}));
    wait_done(addr, &first);
    let second = create(json!({"dataset": "visit2", "chunk_size": 10, "continues": first}));
    let summary = wait_done(addr, &second);
    assert_eq!(summary["continues"], json!(first));
    let net = server.get_json(&format!("/api/v1/sessions/{second}/changes?since=0"), None);
    let scene = &net["scene"];
    let ids = |key: &str| -> Vec<u64> {
        scene[key]
            .as_array()
            .unwrap_or_else(|| panic!("no scene.{key}: {net}"))
            .iter()
            .filter_map(Value::as_u64)
            .collect()
    };
    assert!(!ids("removed").is_empty(), "nothing marked removed: {scene}");
    let moved = scene["moved"].as_array().unwrap();
    assert!(!moved.is_empty(), "no move linked: {scene}");
    // Every scene change names a node the graph has, in that state.
    let graph = &server.get_json(&format!("/api/v1/sessions/{second}/graph"), None)["graph"];
    let node = |id: u64| graph["objects"].as_array().unwrap().iter().find(|o| o["id"] == id).cloned();
    for id in ids("removed") {
        assert!(node(id).is_some_and(|o| o.get("removed").is_some()), "{id} is not marked removed");
    }
    for m in moved {
        let (from, to) = (m["from"].as_u64().unwrap(), m["to"].as_u64().unwrap());
        assert_eq!(node(from).unwrap()["moved_to"], json!(to));
        assert_eq!(node(to).unwrap()["moved_from"], json!(from));
    }
    for id in ids("added") {
        assert!(node(id).is_some_and(|o| o.get("added").is_some()), "{id} is not marked added");
    }
    // The first session's graph is left as it was: nothing removed there.
    let before = &server.get_json(&format!("/api/v1/sessions/{first}/graph"), None)["graph"];
    assert!(before["objects"].as_array().unwrap().iter().all(|o| o.get("removed").is_none()));
}
