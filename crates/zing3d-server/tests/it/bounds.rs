//! Regression tests of absurd but finite values and of paths that escape their folder, each named
//! after the defect it covers.

use serde_json::json;

use crate::client::Client;
use crate::{config, living_room, start};

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_posted_frame_with_a_translation_of_1e308_is_refused_not_acknowledged() {
    let _serial = crate::serial().await;
    let tmp = tempfile::tempdir().unwrap();
    let server = start(config(&tmp.path().join("store"))).await;
    let client = Client::new(server.addr, None);
    let read = zing3d_datasets::ReadOptions { max_frames: Some(1), ..Default::default() };
    let d = zing3d_datasets::open(&living_room(), &read).unwrap();
    let up = d.world_up().up();
    let mut f = d.load(0).unwrap();
    let id = client.frames_session(&f, [up.x, up.y, up.z], 10, 1).await;
    f.world_from_camera.translation.vector.x = 1e308;
    let (status, v) = client.post_frame(&id, &f, None).await;
    assert_eq!(status, 422, "{v}");
    assert!(v.to_string().contains("translation"), "{v}");
    let (_, v) = client.get(&format!("/api/v1/sessions/{id}")).await;
    assert_eq!(v["frames_received"].as_u64(), Some(0), "{v}");
    server.stop().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_session_with_a_principal_point_of_1e308_is_refused() {
    let _serial = crate::serial().await;
    let tmp = tempfile::tempdir().unwrap();
    let server = start(config(&tmp.path().join("store"))).await;
    let client = Client::new(server.addr, None);
    for (k, field) in [
        (json!({"width": 640, "height": 480, "fx": 525.0, "cx": 1e308, "cy": 239.5}), "cx"),
        (json!({"width": 640, "height": 480, "fx": 525.0, "cx": 319.5, "cy": -1e308}), "cy"),
        (json!({"width": 640, "height": 480, "fx": 1e308}), "fx"),
    ] {
        let (status, v) = client.post_json("/api/v1/sessions", &json!({"intrinsics": k})).await;
        assert_eq!(status, 422, "{k}: {v}");
        assert!(v.to_string().contains(field) && v.to_string().contains("outside"), "{k}: {v}");
    }
    server.stop().await;
}
