//! Regression tests of the second hardening round (issue 22), each named after the defect it covers.

use serde_json::json;

use crate::client::Client;
use crate::{config, living_room, start};

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_second_server_on_one_store_is_refused_and_the_first_goes_on() {
    // Item 1: a second `zing3d serve` on the same store resumed the first one's sessions, failed to
    // bind, and left a session stuck for good.
    let _serial = crate::serial().await;
    let tmp = tempfile::tempdir().unwrap();
    let store = tmp.path().join("store");
    let first = start(config(&store)).await;
    let client = Client::new(first.addr, None);
    let read = zing3d_datasets::ReadOptions { max_frames: Some(3), ..Default::default() };
    let d = zing3d_datasets::open(&living_room(), &read).unwrap();
    let up = d.world_up().up();
    let id = client.frames_session(&d.load(0).unwrap(), [up.x, up.y, up.z], 10, 1).await;
    assert_eq!(client.post_frame(&id, &d.load(0).unwrap(), None).await.0, 200);

    // On another port: the store is refused, naming its owner.
    let e = zing3d_server::start(config(&store)).await.expect_err("a second owner is refused");
    let text = e.to_string();
    assert!(text.contains("in use by another zing3d process") && text.contains("one owner"), "{text}");
    // On the first one's port: it cannot bind, and touches nothing before it tries.
    let mut same_port = config(&store);
    same_port.port = first.addr.port();
    let e = zing3d_server::start(same_port).await.expect_err("the port is taken");
    assert!(e.to_string().contains(&first.addr.port().to_string()), "{e}");

    // The first server's session goes on.
    let (status, v) = client.post_frame(&id, &d.load(1).unwrap(), None).await;
    assert_eq!(status, 200, "{v}");
    let (_, v) = client.get(&format!("/api/v1/sessions/{id}")).await;
    assert_eq!((v["state"].as_str(), v["frames_received"].as_u64()), (Some("streaming"), Some(2)), "{v}");
    assert_eq!(v["failures"], json!([]), "{v}");
    first.stop().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn graph_with_if_none_match_of_its_etag_answers_304() {
    // Item 3: `GET .../graph` with `If-None-Match` equal to the ETag it sent answered 200.
    let _serial = crate::serial().await;
    let tmp = tempfile::tempdir().unwrap();
    let server = start(config(&tmp.path().join("store"))).await;
    let client = Client::new(server.addr, None);
    let read = zing3d_datasets::ReadOptions { max_frames: Some(1), ..Default::default() };
    let d = zing3d_datasets::open(&living_room(), &read).unwrap();
    let up = d.world_up().up();
    let id = client.frames_session(&d.load(0).unwrap(), [up.x, up.y, up.z], 10, 1).await;
    let url = format!("{}/api/v1/sessions/{id}/graph", client.base);
    let get = |tag: Option<&str>, clouds: bool| {
        let mut r = client.http.get(if clouds { format!("{url}?clouds=true") } else { url.clone() });
        if let Some(t) = tag {
            r = r.header("if-none-match", t);
        }
        r.send()
    };
    let first = get(None, false).await.unwrap();
    assert_eq!(first.status(), 200);
    let etag = first.headers()["etag"].to_str().unwrap().to_owned();
    let again = get(Some(&etag), false).await.unwrap();
    assert_eq!(again.status(), 304);
    assert_eq!(again.headers()["etag"].to_str().unwrap(), etag);
    assert!(again.bytes().await.unwrap().is_empty());
    // A list holding it, a weak form of it, and `*` match; another version does not.
    for tag in [format!("\"x\", {etag}"), format!("W/{etag}"), "*".to_string()] {
        assert_eq!(get(Some(&tag), false).await.unwrap().status(), 304, "{tag}");
    }
    assert_eq!(get(Some("\"999\""), false).await.unwrap().status(), 200);
    // The graph with clouds is another representation, with its own tag.
    let with_clouds = get(Some(&etag), true).await.unwrap();
    assert_eq!(with_clouds.status(), 200);
    let clouds_tag = with_clouds.headers()["etag"].to_str().unwrap().to_owned();
    assert_ne!(clouds_tag, etag);
    assert_eq!(get(Some(&clouds_tag), true).await.unwrap().status(), 304);
    server.stop().await;
}

/// One raw HTTP/1.1 request; the status.
fn raw_status(addr: std::net::SocketAddr, request: &str) -> u16 {
    use std::io::{Read, Write};
    let mut s = std::net::TcpStream::connect(addr).unwrap();
    s.set_read_timeout(Some(std::time::Duration::from_secs(10))).unwrap();
    s.write_all(request.as_bytes()).unwrap();
    let mut buf = Vec::new();
    let _ = s.read_to_end(&mut buf);
    String::from_utf8_lossy(&buf).split_whitespace().nth(1).and_then(|c| c.parse().ok()).unwrap_or(0)
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_foreign_host_and_a_cross_site_write_are_refused() {
    // Item 17: on the default (loopback, no token), `Host: attacker.example` was served (DNS
    // rebinding), and a cross-site `text/plain` POST to `finish` with a foreign Origin was accepted.
    let _serial = crate::serial().await;
    let tmp = tempfile::tempdir().unwrap();
    let server = start(config(&tmp.path().join("store"))).await;
    let addr = server.addr;
    let client = Client::new(addr, None);
    let read = zing3d_datasets::ReadOptions { max_frames: Some(1), ..Default::default() };
    let d = zing3d_datasets::open(&living_room(), &read).unwrap();
    let up = d.world_up().up();
    let id = client.frames_session(&d.load(0).unwrap(), [up.x, up.y, up.z], 10, 1).await;
    let status = tokio::task::spawn_blocking(move || {
        let get = |host: &str| raw_status(addr, &format!("GET /api/v1/sessions HTTP/1.1\r\nHost: {host}\r\nConnection: close\r\n\r\n"));
        let finish = |origin: &str| {
            raw_status(addr, &format!(
                "POST /api/v1/sessions/{id}/finish HTTP/1.1\r\nHost: {addr}\r\nOrigin: {origin}\r\nContent-Type: text/plain\r\nContent-Length: 2\r\nConnection: close\r\n\r\nhi"
            ))
        };
        (get("attacker.example"), get("attacker.example:8080"), get(&addr.to_string()), get("localhost"),
         finish("http://attacker.example"), finish("null"), finish(&format!("http://{addr}")))
    })
    .await
    .unwrap();
    assert_eq!(status.0, 403, "a foreign host name");
    assert_eq!(status.1, 403, "a foreign host name with a port");
    assert_eq!((status.2, status.3), (200, 200), "this server's address and a loopback name");
    assert_eq!((status.4, status.5), (403, 403), "cross-site writes");
    // The page the server itself serves writes from its own origin.
    assert!(status.6 == 202 || status.6 == 200, "a write from the server's own page: {}", status.6);
    server.stop().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn the_event_stream_of_a_session_that_is_over_ends_after_its_last_progress() {
    // Item 2: the live page's stream of a session already done never ended (a headless
    // `--dump-dom` of `?session=ID` never finished).
    let _serial = crate::serial().await;
    let tmp = tempfile::tempdir().unwrap();
    let server = start(config(&tmp.path().join("store"))).await;
    let client = Client::new(server.addr, None);
    let read = zing3d_datasets::ReadOptions { max_frames: Some(2), ..Default::default() };
    let d = zing3d_datasets::open(&living_room(), &read).unwrap();
    let up = d.world_up().up();
    let id = client.frames_session(&d.load(0).unwrap(), [up.x, up.y, up.z], 10, 1).await;
    for i in 0..2 {
        assert_eq!(client.post_frame(&id, &d.load(i).unwrap(), None).await.0, 200);
    }
    let (status, v) = client.post_json(&format!("/api/v1/sessions/{id}/finish"), &json!({})).await;
    assert!(status == 200 || status == 202, "{status} {v}");
    client.wait_state(&id, "done", 120).await;
    let url = format!("{}/api/v1/sessions/{id}/events?since=0", client.base);
    let body = tokio::time::timeout(std::time::Duration::from_secs(20), async {
        client.http.get(&url).send().await.unwrap().text().await.unwrap()
    })
    .await
    .expect("the stream of a session that is over ends");
    assert!(body.contains("event: progress") && body.contains("\"done\""), "{body}");
    server.stop().await;
}
