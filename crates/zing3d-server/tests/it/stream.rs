//! Streaming a real sequence: the same graph as `zing3d build`, every change to subscribers in order,
//! the reads and exports of a finished session, a dataset mapped on the server's disk.

use std::collections::BTreeSet;

use serde_json::{Value, json};
use zing3d_graph::SceneGraph;

use crate::client::{Client, read_events};
use crate::{built_graph, canonical, config, living_room, start};

fn living_room_frames() -> (Vec<zing3d_datasets::Frame>, [f64; 3]) {
    let read = zing3d_datasets::ReadOptions { stride: 5, ..Default::default() };
    let d = zing3d_datasets::open(&living_room(), &read).unwrap();
    let up = d.world_up().up();
    ((0..d.len()).map(|i| d.load(i).unwrap()).collect(), [up.x, up.y, up.z])
}

fn object_ids(g: &SceneGraph) -> BTreeSet<u64> {
    g.objects().map(|(id, _)| u64::from(id.0)).collect()
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn streaming_the_living_room_gives_the_graph_of_build_and_subscribers_see_every_change_in_order() {
    let _serial = crate::serial().await;
    let tmp = tempfile::tempdir().unwrap();
    let expected_graph = built_graph();
    let expected = canonical(expected_graph.clone());
    let server = start(config(&tmp.path().join("store"))).await;
    let client = Client::new(server.addr, None);
    let (frames, up) = living_room_frames();
    assert_eq!(frames.len(), 43);
    let id = client.frames_session(&frames[0], up, 10, 1).await;

    // A subscriber from version 0, reading until it has seen the last chunk's version (5 chunks).
    let sub = Client::new(server.addr, None);
    let url = format!("/api/v1/sessions/{id}/events?since=0");
    let reader = tokio::spawn(async move {
        read_events(&sub, &url, 120, |evs| {
            evs.iter().any(|e| e.event == "change" && e.id.as_deref() == Some("5"))
        })
        .await
    });

    for (i, f) in frames.iter().enumerate() {
        let (status, v) = client.post_frame(&id, f, Some(i as u64)).await;
        assert_eq!(status, 200, "frame {i}: {v}");
        assert_eq!(v["seq"], i as u64);
        assert_eq!(v["durable"], true);
        assert_eq!(v["chunk"], (i / 10) as u64);
    }
    // A retried frame is acknowledged again and not stored twice.
    let (status, v) = client.post_frame(&id, &frames[3], Some(3)).await;
    assert_eq!((status, &v["duplicate"]), (200, &json!(true)), "{v}");
    let (status, v) = client.post_json(&format!("/api/v1/sessions/{id}/finish"), &json!({})).await;
    assert_eq!(status, 202, "{v}");
    let summary = client.wait_state(&id, "done", 120).await;
    assert_eq!(summary["frames_received"], 43);
    assert_eq!(summary["chunks_applied"], 5);
    assert_eq!(summary["chunks_failed"], 0);
    assert_eq!(summary["version"], 5);

    let (status, v) = client.get(&format!("/api/v1/sessions/{id}/graph?clouds=true")).await;
    assert_eq!(status, 200);
    assert_eq!(v["version"], 5);
    let served = SceneGraph::from_json_str(&v["graph"].to_string()).unwrap();
    crate::assert_same_text(&expected, &canonical(served.clone()), "streamed graph vs build");

    // Every change, in order, once; replaying them gives the final set of objects.
    let events = reader.await.unwrap();
    let changes: Vec<&crate::client::Sse> = events.iter().filter(|e| e.event == "change").collect();
    let ids: Vec<String> = changes.iter().map(|e| e.id.clone().unwrap()).collect();
    assert_eq!(ids, ["1", "2", "3", "4", "5"]);
    assert!(events.iter().any(|e| e.event == "progress"));
    let mut seen = BTreeSet::new();
    let mut merged = 0;
    for e in &changes {
        let v: Value = serde_json::from_str(&e.data).unwrap();
        for o in v["objects"]["added"].as_array().unwrap() {
            assert!(seen.insert(o["id"].as_u64().unwrap()), "object added twice: {o}");
        }
        for o in v["objects"]["removed"].as_array().unwrap() {
            assert!(seen.remove(&o.as_u64().unwrap()), "removed an object never added: {o}");
        }
        merged += v["objects"]["merged"].as_array().unwrap().len();
    }
    assert_eq!(seen, object_ids(&served));
    let report_merges: usize = {
        let report: Value = serde_json::from_str(
            &std::fs::read_to_string(crate::built_dir().join("run_report.json")).unwrap(),
        )
        .unwrap();
        report["chunks"]
            .as_array()
            .unwrap()
            .iter()
            .map(|c| c["mapping"]["duplicates_merged"].as_u64().unwrap_or(0) as usize)
            .sum()
    };
    assert!(merged <= report_merges, "{merged} merges reported, the engine healed {report_merges}");

    // The net change since 0 is the whole graph; since the last version, nothing.
    let (_, v) = client.get(&format!("/api/v1/sessions/{id}/changes?since=0")).await;
    let added: BTreeSet<u64> =
        v["objects"]["added"].as_array().unwrap().iter().map(|o| o["id"].as_u64().unwrap()).collect();
    assert_eq!(added, object_ids(&served));
    assert_eq!(v["objects"]["removed"], json!([]));
    assert_eq!(v["relations"]["added"].as_array().unwrap().len(), served.num_relations());
    let (_, v) = client.get(&format!("/api/v1/sessions/{id}/changes?since=5")).await;
    assert_eq!(v["objects"]["added"], json!([]));
    let (status, _) = client.get(&format!("/api/v1/sessions/{id}/changes?since=6")).await;
    assert_eq!(status, 400);

    // Exports, the map of build, a query, the view model.
    for (format, marker) in [
        ("json", "zing3d-scene-graph"),
        ("graphml", "<graphml"),
        ("node-link", "\"nodes\""),
        ("dot", "digraph"),
        ("ply", "ply"),
    ] {
        let r = reqwest::get(format!("{}/api/v1/sessions/{id}/export/{format}", client.base)).await.unwrap();
        assert_eq!(r.status().as_u16(), 200, "{format}");
        let text = String::from_utf8_lossy(&r.bytes().await.unwrap()).into_owned();
        assert!(text.contains(marker), "{format} export lacks {marker}");
    }
    let (status, _) = client.get(&format!("/api/v1/sessions/{id}/export/xlsx")).await;
    assert_eq!(status, 404);
    // The markers of the current version, in the frame asked for.
    let r = reqwest::get(format!("{}/api/v1/sessions/{id}/export/mcap?frame_id=odom", client.base))
        .await
        .unwrap();
    assert_eq!(r.status().as_u16(), 200);
    let mcap = r.bytes().await.unwrap();
    assert!(mcap.starts_with(b"\x89MCAP0\r\n"), "an MCAP file");
    assert!(mcap.windows(b"/zing3d/markers".len()).any(|w| w == b"/zing3d/markers"));
    assert!(
        mcap.windows(b"visualization_msgs/msg/MarkerArray".len())
            .any(|w| w == b"visualization_msgs/msg/MarkerArray")
    );
    let build_map = crate::built_dir().join("map.yaml");
    let (status, v) = client.get(&format!("/api/v1/sessions/{id}/map")).await;
    if build_map.is_file() {
        assert_eq!(status, 200, "{v}");
        assert_eq!(v["yaml"].as_str().unwrap(), std::fs::read_to_string(&build_map).unwrap());
    } else {
        assert_eq!(status, 404, "build wrote no map, so the session has none: {v}");
    }
    let label = served.objects().next().map(|(_, o)| o.label().to_string()).unwrap();
    let (status, v) = client
        .post_json(&format!("/api/v1/sessions/{id}/query"), &json!({"query": format!("go near the {label}")}))
        .await;
    assert_eq!(status, 200, "{v}");
    let goal = v["goal"]["id"].as_u64().unwrap();
    assert!(object_ids(&served).contains(&goal));
    let (status, v) = client.get(&format!("/api/v1/sessions/{id}/view-model")).await;
    assert_eq!(status, 200);
    assert_eq!(v["version"], 5);
    assert!(v["model"].is_object());

    // A finished session takes no more frames.
    let (status, v) = client.post_frame(&id, &frames[0], None).await;
    assert_eq!(status, 409, "{v}");
    server.stop().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_dataset_on_the_servers_disk_maps_to_the_graph_of_build() {
    let _serial = crate::serial().await;
    let tmp = tempfile::tempdir().unwrap();
    let expected = canonical(built_graph());
    let mut c = config(&tmp.path().join("store"));
    c.datasets_root = Some(crate::data_dir());
    let server = start(c).await;
    let client = Client::new(server.addr, None);
    let (status, v) = client
        .post_json("/api/v1/sessions", &json!({"dataset": "icl_livingroom1", "stride": 5, "chunk_size": 10}))
        .await;
    assert_eq!(status, 201, "{v}");
    let id = v["id"].as_str().unwrap().to_owned();
    let summary = client.wait_state(&id, "done", 180).await;
    assert_eq!(summary["frames_kept"], 43);
    let (_, v) = client.get(&format!("/api/v1/sessions/{id}/graph?clouds=true")).await;
    let served = SceneGraph::from_json_str(&v["graph"].to_string()).unwrap();
    crate::assert_same_text(&expected, &canonical(served), "dataset session vs build");
    // Paths that leave the root, or are absolute, are refused.
    for bad in ["../shared/data/icl_livingroom1", "/etc", "icl_livingroom1/../../x", ""] {
        let (status, v) = client.post_json("/api/v1/sessions", &json!({"dataset": bad})).await;
        assert!(status == 403 || status == 404, "{bad}: {status} {v}");
    }
    server.stop().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn the_stride_keeps_every_nth_frame_and_chunks_follow_it() {
    let _serial = crate::serial().await;
    let tmp = tempfile::tempdir().unwrap();
    let server = start(config(&tmp.path().join("store"))).await;
    let client = Client::new(server.addr, None);
    let read = zing3d_datasets::ReadOptions { max_frames: Some(7), ..Default::default() };
    let d = zing3d_datasets::open(&living_room(), &read).unwrap();
    let up = d.world_up().up();
    let f0 = d.load(0).unwrap();
    let id = client.frames_session(&f0, [up.x, up.y, up.z], 2, 3).await;
    let (_, v) = client.get(&format!("/api/v1/sessions/{id}")).await;
    assert!(v.get("camera_in_world").is_none(), "no camera before a frame: {v}");
    let mut kept = Vec::new();
    for i in 0..7 {
        let frame = d.load(i).unwrap();
        let (status, v) = client.post_frame(&id, &frame, None).await;
        assert_eq!(status, 200, "{v}");
        kept.push((v["kept"].as_bool().unwrap(), v["chunk"].clone()));
        // The newest frame's camera position, kept by the stride or not.
        let t = frame.world_from_camera.translation.vector;
        let (_, v) = client.get(&format!("/api/v1/sessions/{id}")).await;
        assert_eq!(v["camera_in_world"], json!([t.x, t.y, t.z]), "frame {i}: {v}");
    }
    assert_eq!(
        kept,
        vec![
            (true, json!(0)),
            (false, json!(null)),
            (false, json!(null)),
            (true, json!(0)),
            (false, json!(null)),
            (false, json!(null)),
            (true, json!(1))
        ]
    );
    let (_, v) = client.get(&format!("/api/v1/sessions/{id}")).await;
    assert_eq!((v["frames_received"].as_u64(), v["frames_kept"].as_u64()), (Some(7), Some(3)));
    // An out-of-order seq is refused, naming the expected one.
    let (status, v) = client.post_frame(&id, &f0, Some(9)).await;
    assert_eq!(status, 409);
    assert!(v["error"]["message"].as_str().unwrap().contains("expects 7"), "{v}");
    server.stop().await;

    // After a restart the summary still has the newest frame's camera (from the store).
    let t = d.load(6).unwrap().world_from_camera.translation.vector;
    // The old sessions let go of the store shortly after `stop`.
    let deadline = std::time::Instant::now() + std::time::Duration::from_secs(30);
    let server = loop {
        match zing3d_server::start(config(&tmp.path().join("store"))).await {
            Ok(s) => break s,
            Err(_) if std::time::Instant::now() < deadline => {
                tokio::time::sleep(std::time::Duration::from_millis(100)).await;
            }
            Err(e) => panic!("{e}"),
        }
    };
    let (_, v) = Client::new(server.addr, None).get(&format!("/api/v1/sessions/{id}")).await;
    assert_eq!(v["camera_in_world"], json!([t.x, t.y, t.z]), "restored: {v}");
    server.stop().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_chunk_whose_answer_is_missing_is_recorded_as_failed_and_the_session_goes_on() {
    let _serial = crate::serial().await;
    let tmp = tempfile::tempdir().unwrap();
    // The recorded answers without chunk 1's.
    let answers = tmp.path().join("answers");
    std::fs::create_dir_all(&answers).unwrap();
    for i in [0, 2, 3, 4] {
        let name = format!("chunk_{i:02}.json");
        std::fs::copy(living_room().join("reference_2dsg").join(&name), answers.join(&name)).unwrap();
    }
    let vlm = zing3d_vlm::VlmConfig::default()
        .resolve(&zing3d_vlm::VlmOverrides {
            backend: Some(format!("replay:{}", answers.display())),
            no_cache: true,
            ..Default::default()
        })
        .unwrap();
    let mut c = config(&tmp.path().join("store"));
    c.vlm = vlm;
    let server = start(c).await;
    let client = Client::new(server.addr, None);
    let (frames, up) = living_room_frames();
    let id = client.frames_session(&frames[0], up, 10, 1).await;
    for (i, f) in frames.iter().enumerate() {
        let (status, v) = client.post_frame(&id, f, Some(i as u64)).await;
        assert_eq!(status, 200, "{v}");
    }
    client.post_json(&format!("/api/v1/sessions/{id}/finish"), &json!({})).await;
    let summary = client.wait_state(&id, "done", 120).await;
    assert_eq!(
        (summary["chunks_applied"].as_u64(), summary["chunks_failed"].as_u64()),
        (Some(4), Some(1)),
        "{summary}"
    );
    assert_eq!(summary["version"], 5, "a failed chunk makes a version with no change");
    // A repeated finish answers the summary again.
    let (status, v) = client.post_json(&format!("/api/v1/sessions/{id}/finish"), &json!({})).await;
    assert_eq!((status, &v["state"]), (202, &json!("done")), "{v}");
    let failure = summary["failures"][0].as_str().unwrap();
    assert!(failure.starts_with("chunk 1:") && failure.contains("chunk_01.json"), "{failure}");
    let (_, v) = client.get(&format!("/api/v1/sessions/{id}/changes?since=1")).await;
    assert_eq!(v["version"], 5);
    let (_, m) = client.get("/metrics").await;
    assert!(m.is_null(), "metrics are text, not JSON");
    let text = reqwest::get(format!("{}/metrics", client.base)).await.unwrap().text().await.unwrap();
    assert!(text.contains("zing3d_chunks_failed_total 1\n"), "{text}");
    assert!(text.contains("zing3d_chunks_applied_total 4\n"), "{text}");
    server.stop().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_session_continues_a_finished_one_as_its_next_visit() {
    let _serial = crate::serial().await;
    let tmp = tempfile::tempdir().unwrap();
    let mut c = config(&tmp.path().join("store"));
    c.datasets_root = Some(crate::data_dir());
    let server = start(c).await;
    let client = Client::new(server.addr, None);
    let body = json!({"dataset": "icl_livingroom1", "stride": 5, "chunk_size": 10});
    let (status, v) = client.post_json("/api/v1/sessions", &body).await;
    assert_eq!(status, 201, "{v}");
    let first = v["id"].as_str().unwrap().to_owned();
    let mut again = body.clone();
    again["continues"] = json!(first);
    // Not one still taking frames.
    let read = zing3d_datasets::ReadOptions { max_frames: Some(1), ..Default::default() };
    let f0 = zing3d_datasets::open(&living_room(), &read).unwrap().load(0).unwrap();
    let streaming = client.frames_session(&f0, [0.0, 1.0, 0.0], 10, 1).await;
    let mut early = body.clone();
    early["continues"] = json!(streaming);
    let (status, v) = client.post_json("/api/v1/sessions", &early).await;
    assert_eq!(status, 409, "{v}");
    assert!(v["error"]["message"].as_str().unwrap().contains("streaming"), "{v}");
    client.wait_state(&first, "done", 180).await;
    let (_, v) = client.get(&format!("/api/v1/sessions/{first}/graph")).await;
    let before = SceneGraph::from_json_str(&v["graph"].to_string()).unwrap();
    let (status, v) = client.post_json("/api/v1/sessions", &again).await;
    assert_eq!(status, 201, "{v}");
    assert_eq!(v["continues"], json!(first));
    let second = v["id"].as_str().unwrap().to_owned();
    client.wait_state(&second, "done", 180).await;
    let (_, v) = client.get(&format!("/api/v1/sessions/{second}/graph")).await;
    let after = SceneGraph::from_json_str(&v["graph"].to_string()).unwrap();
    // The same frames again: the objects keep their ids and first sightings, and were seen again in
    // visit 2.
    let mut kept = 0;
    for (id, o) in before.objects() {
        if let Some(a) = after.object(id) {
            kept += 1;
            assert_eq!(a.first_seen.map(|s| s.visit), Some(1), "{}", o.label());
        }
    }
    assert!(2 * kept >= before.num_objects(), "{kept} of {} kept", before.num_objects());
    assert!(after.objects().any(|(_, o)| o.last_seen.is_some_and(|s| s.visit == 2)));
    assert!(after.objects().all(|(_, o)| o.removed.is_none()), "nothing was taken away");
    // Unknown, or another up axis: refused.
    let mut unknown = body.clone();
    unknown["continues"] = json!("s0000000000000000");
    assert_eq!(client.post_json("/api/v1/sessions", &unknown).await.0, 404);
    let mut tilted = again.clone();
    tilted["world_up"] = json!([1.0, 0.0, 0.0]);
    let (status, v) = client.post_json("/api/v1/sessions", &tilted).await;
    assert_eq!(status, 422, "{v}");
    server.stop().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_session_sends_the_vlm_a_budget_of_frames_and_spreads_the_answer() {
    let _serial = crate::serial().await;
    let tmp = tempfile::tempdir().unwrap();
    let store_dir = tmp.path().join("store");
    let mut c = config(&store_dir);
    c.datasets_root = Some(crate::data_dir());
    let server = start(c).await;
    let client = Client::new(server.addr, None);
    let body = json!({"dataset": "icl_livingroom1", "stride": 5, "chunk_size": 10, "frames_per_call": 3});
    let (status, v) = client.post_json("/api/v1/sessions", &body).await;
    assert_eq!(status, 201, "{v}");
    let id = v["id"].as_str().unwrap().to_owned();
    client.wait_state(&id, "done", 180).await;
    let (_, v) = client.get(&format!("/api/v1/sessions/{id}/graph")).await;
    assert!(SceneGraph::from_json_str(&v["graph"].to_string()).unwrap().num_objects() > 0);
    // A budget is a positive count no larger than a chunk, or "all".
    for bad in [json!(0), json!(11), json!("some"), json!(true)] {
        let mut b = body.clone();
        b["frames_per_call"] = bad.clone();
        let (status, v) = client.post_json("/api/v1/sessions", &b).await;
        assert_eq!(status, 422, "{bad}: {v}");
    }
    server.stop().await;
    // The stored answers: each call sent at most 3 images, and the answer covers the chunk's frames.
    // The server lets go of the store shortly after `stop`.
    let deadline = std::time::Instant::now() + std::time::Duration::from_secs(30);
    let store = loop {
        match zing3d_store::Store::open(&store_dir) {
            Ok(s) => break s,
            Err(_) if std::time::Instant::now() < deadline => {
                tokio::time::sleep(std::time::Duration::from_millis(100)).await;
            }
            Err(e) => panic!("{e}"),
        }
    };
    let versions = store.versions(&id).unwrap();
    assert_eq!(versions.len(), 5, "43 frames, 5 chunks");
    for v in &versions {
        let r: Value = serde_json::from_str(&v.record).unwrap();
        let chunk = r["frames"].as_array().unwrap().len();
        let sent = r["frames_sent"].as_array().map_or(chunk, Vec::len);
        assert!(
            sent <= 3 && (sent < chunk || chunk <= 3),
            "chunk {}: {sent} of {chunk} sent: {r}",
            v.chunk_index
        );
        assert!(
            r["mapping"]["objects_lifted"].as_u64().unwrap_or(0) > 0,
            "chunk {}: nothing mapped",
            v.chunk_index
        );
    }
}
