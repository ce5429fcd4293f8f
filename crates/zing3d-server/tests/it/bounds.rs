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

/// Serves `graph.json` of `folder` read-only and answers its map's status.
async fn map_status(folder: &std::path::Path) -> u16 {
    let mut c = config(&folder.join("unused-store"));
    c.graph = Some(folder.join("graph.json"));
    let server = start(c).await;
    let status = Client::new(server.addr, None).get("/api/v1/sessions/graph/map").await.0;
    server.stop().await;
    status
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_served_graph_naming_a_map_outside_its_folder_or_an_image_outside_the_maps_is_served_without_it() {
    let _serial = crate::serial().await;
    let mut graph = crate::built_graph();
    let built = crate::built_dir();
    let tmp = tempfile::tempdir().unwrap();
    let folder = tmp.path().join("served");
    std::fs::create_dir_all(&folder).unwrap();
    let write_graph = |graph: &zing3d_graph::SceneGraph| {
        let opts = zing3d_graph::SaveOptions { include_clouds: true, pretty: false };
        std::fs::write(folder.join("graph.json"), graph.to_json_string(&opts).unwrap()).unwrap();
    };
    let yaml = std::fs::read_to_string(built.join("map.yaml")).unwrap();
    std::fs::copy(built.join("map.pgm"), folder.join("map.pgm")).unwrap();
    // The control: the map beside the graph is served.
    std::fs::write(folder.join("map.yaml"), &yaml).unwrap();
    graph.building_mut().map = Some("map.yaml".into());
    write_graph(&graph);
    assert_eq!(map_status(&folder).await, 200);
    // `building.map: ../elsewhere.yaml`, whose image is an absolute path: not served.
    let absolute = yaml.replace("image: map.pgm", &format!("image: {}", built.join("map.pgm").display()));
    assert_ne!(absolute, yaml);
    std::fs::write(tmp.path().join("elsewhere.yaml"), &absolute).unwrap();
    graph.building_mut().map = Some("../elsewhere.yaml".into());
    write_graph(&graph);
    assert_eq!(map_status(&folder).await, 404);
    // The map inside the folder, its image outside it: not served either.
    std::fs::write(folder.join("map.yaml"), &absolute).unwrap();
    graph.building_mut().map = Some("map.yaml".into());
    write_graph(&graph);
    assert_eq!(map_status(&folder).await, 404);
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_dataset_under_datasets_naming_files_outside_the_root_or_linking_out_of_it_is_refused() {
    let _serial = crate::serial().await;
    let tmp = tempfile::tempdir().unwrap();
    let (root, outside) = (tmp.path().join("root"), tmp.path().join("outside"));
    let ds = root.join("ds");
    std::fs::create_dir_all(&ds).unwrap();
    std::fs::create_dir_all(&outside).unwrap();
    let icl = living_room();
    std::fs::copy(icl.join("image/00000.jpg"), outside.join("secret.jpg")).unwrap();
    std::fs::copy(icl.join("image/00000.jpg"), ds.join("rgb.jpg")).unwrap();
    std::fs::copy(icl.join("depth/00000.png"), ds.join("depth.png")).unwrap();
    let manifest = |color: &str| {
        format!(
            "format = \"zing3d-manifest\"\nversion = 1\n[camera]\nwidth = 640\nheight = 480\nfx = 525.0\n\
             [[frames]]\ncolor = \"{color}\"\ndepth = \"depth.png\"\n\
             world_from_camera = [1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1]\n"
        )
    };
    let mut c = config(&tmp.path().join("store"));
    c.datasets_root = Some(root.clone());
    let server = start(c).await;
    let client = Client::new(server.addr, None);
    let body = json!({"dataset": "ds", "chunk_size": 10});
    let create = || client.post_json("/api/v1/sessions", &body);
    std::fs::write(ds.join("zing3d.toml"), manifest("../../outside/secret.jpg")).unwrap();
    let (status, v) = create().await;
    assert_eq!(status, 422, "{v}");
    assert!(v.to_string().contains("outside"), "{v}");
    #[cfg(unix)]
    {
        std::fs::write(ds.join("zing3d.toml"), manifest("rgb.jpg")).unwrap();
        std::fs::remove_file(ds.join("rgb.jpg")).unwrap();
        std::os::unix::fs::symlink(outside.join("secret.jpg"), ds.join("rgb.jpg")).unwrap();
        let (status, v) = create().await;
        assert_eq!(status, 422, "{v}");
        assert!(v.to_string().contains("outside"), "{v}");
        // The control: the same dataset with its own image is mapped.
        std::fs::remove_file(ds.join("rgb.jpg")).unwrap();
        std::fs::copy(icl.join("image/00000.jpg"), ds.join("rgb.jpg")).unwrap();
        let (status, v) = create().await;
        assert_eq!(status, 201, "{v}");
    }
    server.stop().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_query_pose_of_1e308_is_refused() {
    let _serial = crate::serial().await;
    let tmp = tempfile::tempdir().unwrap();
    let server = start(config(&tmp.path().join("store"))).await;
    let client = Client::new(server.addr, None);
    let read = zing3d_datasets::ReadOptions { max_frames: Some(1), ..Default::default() };
    let d = zing3d_datasets::open(&living_room(), &read).unwrap();
    let up = d.world_up().up();
    let id = client.frames_session(&d.load(0).unwrap(), [up.x, up.y, up.z], 10, 1).await;
    let path = format!("/api/v1/sessions/{id}/query");
    let (status, v) =
        client.post_json(&path, &json!({"query": "go near the sofa", "pose": [1e308, 0.0, 0.0]})).await;
    assert_eq!(status, 422, "{v}");
    assert!(v.to_string().contains("within"), "{v}");
    server.stop().await;
}
