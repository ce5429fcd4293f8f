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

/// A frames session of the living room's first `n` frames, finished and mapped.
async fn done_session(client: &Client, d: &zing3d_datasets::Dataset, n: usize) -> String {
    let up = d.world_up().up();
    let id = client.frames_session(&d.load(0).unwrap(), [up.x, up.y, up.z], 10, 1).await;
    for i in 0..n {
        assert_eq!(client.post_frame(&id, &d.load(i).unwrap(), None).await.0, 200);
    }
    let (status, v) = client.post_json(&format!("/api/v1/sessions/{id}/finish"), &json!({})).await;
    assert!(status == 200 || status == 202, "{status} {v}");
    client.wait_state(&id, "done", 120).await;
    id
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn one_session_that_cannot_be_restored_is_failed_and_the_others_are_served() {
    // Item 14: a corrupted snapshot row, unreadable settings, or a VLM that cannot be built kept the
    // whole server from starting. Finished sessions need no VLM; a broken one is failed with its
    // reason, the rest serve, and the API deletes a session.
    let _serial = crate::serial().await;
    let tmp = tempfile::tempdir().unwrap();
    let store = tmp.path().join("store");
    let read = zing3d_datasets::ReadOptions { max_frames: Some(2), ..Default::default() };
    let d = zing3d_datasets::open(&living_room(), &read).unwrap();
    let server = start(config(&store)).await;
    let client = Client::new(server.addr, None);
    let good = done_session(&client, &d, 2).await;
    let bad_snapshot = done_session(&client, &d, 1).await;
    let bad_spec = done_session(&client, &d, 1).await;
    let (_, before) = client.get(&format!("/api/v1/sessions/{good}/graph")).await;
    server.stop().await;
    // Wait for the first server's store to be released (its sessions' threads end).
    let deadline = std::time::Instant::now() + std::time::Duration::from_secs(30);
    while zing3d_store::Store::open(&store).is_err() {
        assert!(std::time::Instant::now() < deadline, "the store stays locked");
        tokio::time::sleep(std::time::Duration::from_millis(100)).await;
    }
    {
        let db = rusqlite::Connection::open(store.join(zing3d_store::DB_FILE)).unwrap();
        db.execute("UPDATE snapshots SET graph = '{\"broken' WHERE session_id = ?1", [&bad_snapshot])
            .unwrap();
        db.execute("UPDATE sessions SET spec = 'not json' WHERE id = ?1", [&bad_spec]).unwrap();
    }
    // Restarted with a VLM that cannot be built (Gemini without a key): finished sessions need none.
    let mut c = config(&store);
    c.vlm = zing3d_vlm::VlmConfig::default()
        .resolve(&zing3d_vlm::VlmOverrides { backend: Some("gemini".into()), ..Default::default() })
        .unwrap();
    c.vlm.api_key = None;
    let server =
        zing3d_server::start(c).await.expect("a broken session does not keep the server from starting");
    let client = Client::new(server.addr, None);
    let (status, list) = client.get("/api/v1/sessions").await;
    assert_eq!(status, 200, "{list}");
    let state_of = |id: &str| {
        list["sessions"].as_array().unwrap().iter().find(|s| s["id"] == id).cloned().unwrap_or_default()
    };
    assert_eq!(state_of(&good)["state"], "done", "{list}");
    assert!(state_of(&good).get("error").is_none(), "{list}");
    for id in [&bad_snapshot, &bad_spec] {
        let s = state_of(id);
        assert_eq!(s["state"], "failed", "{list}");
        assert!(s["error"].as_str().is_some_and(|e| e.contains("could not be restored")), "{s}");
    }
    assert_eq!(state_of(&bad_spec)["source"], "unreadable", "{list}");
    // The good session serves the graph it had.
    let (_, after) = client.get(&format!("/api/v1/sessions/{good}/graph")).await;
    assert_eq!(after["objects"], before["objects"]);
    // A broken session takes no frames and says why.
    let (status, v) = client.post_frame(&bad_snapshot, &d.load(0).unwrap(), None).await;
    assert_eq!(status, 409, "{v}");
    assert!(v.to_string().contains("could not be restored"), "{v}");

    // DELETE removes a session, from the list and the store; a second DELETE finds none.
    let url = |id: &str| format!("{}/api/v1/sessions/{id}", client.base);
    for id in [&bad_snapshot, &bad_spec, &good] {
        assert_eq!(client.http.delete(url(id)).send().await.unwrap().status(), 204, "{id}");
        assert_eq!(client.http.delete(url(id)).send().await.unwrap().status(), 404, "{id}");
    }
    let (_, list) = client.get("/api/v1/sessions").await;
    assert_eq!(list["sessions"], json!([]), "{list}");
    server.stop().await;
    let deadline = std::time::Instant::now() + std::time::Duration::from_secs(30);
    let reopened = loop {
        match zing3d_store::Store::open(&store) {
            Ok(s) => break s,
            Err(_) if std::time::Instant::now() < deadline => {
                tokio::time::sleep(std::time::Duration::from_millis(100)).await;
            }
            Err(e) => panic!("{e}"),
        }
    };
    assert!(reopened.sessions().unwrap().is_empty());
    assert_eq!(reopened.frame_count(&good).unwrap(), 0);
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_session_deleted_while_it_streams_stops_and_its_stream_ends() {
    // Item 14: the API can delete a session, also one still taking frames.
    let _serial = crate::serial().await;
    let tmp = tempfile::tempdir().unwrap();
    let server = start(config(&tmp.path().join("store"))).await;
    let client = Client::new(server.addr, None);
    let read = zing3d_datasets::ReadOptions { max_frames: Some(3), ..Default::default() };
    let d = zing3d_datasets::open(&living_room(), &read).unwrap();
    let up = d.world_up().up();
    let id = client.frames_session(&d.load(0).unwrap(), [up.x, up.y, up.z], 2, 1).await;
    for i in 0..3 {
        assert_eq!(client.post_frame(&id, &d.load(i).unwrap(), None).await.0, 200);
    }
    let events = client.http.get(format!("{}/api/v1/sessions/{id}/events", client.base)).send();
    let events = tokio::spawn(async move { events.await.unwrap().text().await.unwrap() });
    tokio::time::sleep(std::time::Duration::from_millis(300)).await;
    let url = format!("{}/api/v1/sessions/{id}", client.base);
    assert_eq!(client.http.delete(&url).send().await.unwrap().status(), 204);
    let body = tokio::time::timeout(std::time::Duration::from_secs(20), events)
        .await
        .expect("the stream of a deleted session ends")
        .unwrap();
    assert!(body.contains("event: progress"), "{body}");
    assert_eq!(client.get(&format!("/api/v1/sessions/{id}")).await.0, 404);
    assert_eq!(client.post_frame(&id, &d.load(0).unwrap(), None).await.0, 404);
    server.stop().await;
}

/// A VLM that is down while its switch is on (a 503 on every call), and otherwise the replayed answers.
#[derive(Debug)]
struct Flaky {
    inner: std::sync::Arc<dyn zing3d_vlm::VlmBackend>,
    down: std::sync::Arc<std::sync::atomic::AtomicBool>,
}

impl zing3d_vlm::VlmBackend for Flaky {
    fn name(&self) -> &str {
        self.inner.name()
    }
    fn model(&self) -> &str {
        self.inner.model()
    }
    fn box_convention(&self) -> zing3d_vlm::BoxConvention {
        self.inner.box_convention()
    }
    fn wants_images(&self) -> bool {
        self.inner.wants_images()
    }
    fn cacheable(&self) -> bool {
        false
    }
    fn replays_recordings(&self) -> bool {
        self.inner.replays_recordings()
    }
    fn call<'a>(
        &'a self,
        call: &'a zing3d_vlm::VlmCall,
    ) -> zing3d_vlm::BoxFuture<'a, zing3d_vlm::Result<zing3d_vlm::VlmReply>> {
        if self.down.load(std::sync::atomic::Ordering::SeqCst) {
            return Box::pin(async {
                Err(zing3d_vlm::Error::Http {
                    backend: "flaky".into(),
                    status: 503,
                    body: "the model is overloaded".into(),
                    requests: 1,
                })
            });
        }
        self.inner.call(call)
    }
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_chunk_whose_vlm_call_failed_keeps_its_images_and_is_retried_by_the_api_and_on_restart() {
    // Item 16: in `serve`, a chunk whose VLM call failed was dropped for good and its images deleted;
    // after the VLM recovered and the server restarted, it was still failed.
    let _serial = crate::serial().await;
    let tmp = tempfile::tempdir().unwrap();
    let store = tmp.path().join("store");
    let down = std::sync::Arc::new(std::sync::atomic::AtomicBool::new(true));
    let flaky_config = |down: &std::sync::Arc<std::sync::atomic::AtomicBool>| {
        let mut c = config(&store);
        let (vlm, down) = (c.vlm.clone(), std::sync::Arc::clone(down));
        c.backends = Some(std::sync::Arc::new(move |r: &zing3d_server::BackendRequest<'_>| {
            let inner = zing3d_server::default_backend(&vlm, r).map_err(|e| e.to_string())?;
            Ok(std::sync::Arc::new(Flaky { inner, down: std::sync::Arc::clone(&down) })
                as std::sync::Arc<dyn zing3d_vlm::VlmBackend>)
        }));
        c
    };
    let read = zing3d_datasets::ReadOptions { stride: 5, max_frames: Some(20), ..Default::default() };
    let d = zing3d_datasets::open(&living_room(), &read).unwrap();
    let up = d.world_up().up();
    let server = start(flaky_config(&down)).await;
    let client = Client::new(server.addr, None);
    let id = client.frames_session(&d.load(0).unwrap(), [up.x, up.y, up.z], 10, 1).await;
    // Chunk 0 fails (the VLM is down), chunk 1 is applied.
    for i in 0..10 {
        assert_eq!(client.post_frame(&id, &d.load(i).unwrap(), None).await.0, 200);
    }
    let v = wait_for(&client, &id, |v| v["chunks_failed"] == 1).await;
    assert!(v["failures"][0].as_str().unwrap().contains("503"), "{v}");
    down.store(false, std::sync::atomic::Ordering::SeqCst);
    for i in 10..20 {
        assert_eq!(client.post_frame(&id, &d.load(i).unwrap(), None).await.0, 200);
    }
    let v = wait_for(&client, &id, |v| v["chunks_applied"] == 1).await;
    assert_eq!(v["chunks_failed"], 1, "{v}");
    let objects_one_chunk = v["objects"].as_u64().unwrap();
    // Tried again by the API, while the VLM is back: applied as a version of its own.
    let (status, r) = client.post_json(&format!("/api/v1/sessions/{id}/retry"), &json!({})).await;
    assert_eq!(status, 202, "{r}");
    assert_eq!(r["retrying"], json!([0]), "{r}");
    let v = wait_for(&client, &id, |v| v["chunks_applied"] == 2 && v["chunks_retrying"] == 0).await;
    assert_eq!((v["chunks_failed"].as_u64(), v["version"].as_u64()), (Some(0), Some(3)), "{v}");
    assert_eq!(v["failures"], json!([]), "{v}");
    assert!(v["objects"].as_u64().unwrap() >= objects_one_chunk, "{v}");
    // Nothing is left to try.
    let (status, r) = client.post_json(&format!("/api/v1/sessions/{id}/retry"), &json!({})).await;
    assert_eq!((status, r["retrying"].clone()), (202, json!([])), "{r}");

    // A second session whose chunk fails, then the server restarts with the VLM back: it is retried.
    down.store(true, std::sync::atomic::Ordering::SeqCst);
    let id2 = client.frames_session(&d.load(0).unwrap(), [up.x, up.y, up.z], 10, 1).await;
    for i in 0..10 {
        assert_eq!(client.post_frame(&id2, &d.load(i).unwrap(), None).await.0, 200);
    }
    client.post_json(&format!("/api/v1/sessions/{id2}/finish"), &json!({})).await;
    let v = client.wait_state(&id2, "done", 120).await;
    assert_eq!(v["chunks_failed"], 1, "{v}");
    server.stop().await;
    down.store(false, std::sync::atomic::Ordering::SeqCst);
    let deadline = std::time::Instant::now() + std::time::Duration::from_secs(30);
    let server = loop {
        match zing3d_server::start(flaky_config(&down)).await {
            Ok(s) => break s,
            Err(_) if std::time::Instant::now() < deadline => {
                tokio::time::sleep(std::time::Duration::from_millis(100)).await;
            }
            Err(e) => panic!("{e}"),
        }
    };
    let client = Client::new(server.addr, None);
    let v = wait_for(&client, &id2, |v| v["chunks_applied"] == 1 && v["state"] == "done").await;
    assert_eq!((v["chunks_failed"].as_u64(), v["version"].as_u64()), (Some(0), Some(2)), "{v}");
    assert!(v["objects"].as_u64().unwrap() > 0, "{v}");
    server.stop().await;
}

/// Polls a session's summary until `ok` holds (at most a minute).
async fn wait_for(client: &Client, id: &str, ok: impl Fn(&serde_json::Value) -> bool) -> serde_json::Value {
    let deadline = std::time::Instant::now() + std::time::Duration::from_secs(60);
    loop {
        let (_, v) = client.get(&format!("/api/v1/sessions/{id}")).await;
        if ok(&v) {
            return v;
        }
        assert!(std::time::Instant::now() < deadline, "timed out: {v}");
        tokio::time::sleep(std::time::Duration::from_millis(50)).await;
    }
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn connections_with_unfinished_headers_or_trickled_bodies_are_cut_and_do_not_starve_healthz() {
    // Item 13: 400 connections with unfinished headers stayed open 40 s, uploads trickling 25 bytes/s
    // likewise, and with few descriptors `/healthz` stopped answering; all before auth.
    use std::io::{Read, Write};
    let _serial = crate::serial().await;
    let tmp = tempfile::tempdir().unwrap();
    let mut c = config(&tmp.path().join("store"));
    c.limits.max_connections = 8;
    c.limits.header_read_timeout_s = 1.0;
    c.limits.body_read_timeout_s = 1.0;
    let server = start(c).await;
    let addr = server.addr;
    let outcome = tokio::task::spawn_blocking(move || {
        // Eight connections that never finish their headers take every slot.
        let mut slow: Vec<std::net::TcpStream> = (0..8)
            .map(|_| {
                let mut s = std::net::TcpStream::connect(addr).unwrap();
                s.write_all(b"GET /healthz HTTP/1.1\r\nHost: 127.0.0.1\r\nX-Slow: ").unwrap();
                s
            })
            .collect();
        let t = std::time::Instant::now();
        // `/healthz` waits in the listen queue until the header timeout cuts the slow ones.
        let healthz =
            raw_status(addr, "GET /healthz HTTP/1.1\r\nHost: 127.0.0.1\r\nConnection: close\r\n\r\n");
        let waited = t.elapsed();
        // The slow connections were closed by the server.
        let closed = slow
            .iter_mut()
            .map(|s| {
                s.set_read_timeout(Some(std::time::Duration::from_secs(5))).unwrap();
                let mut buf = [0u8; 256];
                // Either an answer (408) and then the end, or the end at once.
                loop {
                    match s.read(&mut buf) {
                        Ok(0) => break true,
                        Ok(_) => {}
                        Err(_) => break false,
                    }
                }
            })
            .filter(|closed| *closed)
            .count();
        // A body that trickles gets 408 within the body timeout.
        let mut s = std::net::TcpStream::connect(addr).unwrap();
        s.write_all(
            b"POST /api/v1/sessions HTTP/1.1\r\nHost: 127.0.0.1\r\nContent-Type: application/json\r\n\
              Content-Length: 1000\r\n\r\n{",
        )
        .unwrap();
        let t = std::time::Instant::now();
        let mut status = String::new();
        s.set_read_timeout(Some(std::time::Duration::from_millis(100))).unwrap();
        let mut buf = [0u8; 512];
        while t.elapsed() < std::time::Duration::from_secs(10) {
            let _ = s.write_all(b" ");
            match s.read(&mut buf) {
                Ok(n) if n > 0 => {
                    status = String::from_utf8_lossy(&buf[..n]).into_owned();
                    break;
                }
                Ok(_) => break,
                Err(_) => {}
            }
        }
        (healthz, waited, closed, status, t.elapsed())
    })
    .await
    .unwrap();
    let (healthz, waited, closed, trickle, trickle_time) = outcome;
    assert_eq!(healthz, 200);
    assert!(waited < std::time::Duration::from_secs(8), "healthz waited {waited:?}");
    assert_eq!(closed, 8, "the slow connections are closed");
    assert!(trickle.starts_with("HTTP/1.1 408"), "{trickle}");
    assert!(trickle_time < std::time::Duration::from_secs(8), "{trickle_time:?}");
    server.stop().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn uploads_beyond_the_bytes_in_flight_and_subscribers_beyond_the_cap_get_503() {
    // Item 13: no cap on total upload memory (10 concurrent 60 MiB uploads held 588 MB) nor on SSE
    // subscribers (1,000 took 1,000 descriptors).
    use std::io::Write;
    let _serial = crate::serial().await;
    let tmp = tempfile::tempdir().unwrap();
    let mut c = config(&tmp.path().join("store"));
    c.limits.max_frame_bytes = 8 << 20;
    c.limits.max_body_bytes_in_flight = 8 << 20;
    c.limits.max_event_clients = 2;
    let server = start(c).await;
    let client = Client::new(server.addr, None);
    let read = zing3d_datasets::ReadOptions { max_frames: Some(1), ..Default::default() };
    let d = zing3d_datasets::open(&living_room(), &read).unwrap();
    let up = d.world_up().up();
    let id = client.frames_session(&d.load(0).unwrap(), [up.x, up.y, up.z], 10, 1).await;
    // One upload of the whole budget, still arriving.
    let mut held = std::net::TcpStream::connect(server.addr).unwrap();
    write!(
        held,
        "POST /api/v1/sessions/{id}/frames HTTP/1.1\r\nHost: 127.0.0.1\r\n\
         Content-Type: multipart/form-data; boundary=b\r\nContent-Length: {}\r\n\r\n--b\r\n",
        8 << 20
    )
    .unwrap();
    tokio::time::sleep(std::time::Duration::from_millis(300)).await;
    let (status, v) = client.post_frame(&id, &d.load(0).unwrap(), None).await;
    assert_eq!(status, 503, "{v}");
    assert!(v.to_string().contains("uploads in flight"), "{v}");
    drop(held);
    // Its bytes are given back when it ends.
    let deadline = std::time::Instant::now() + std::time::Duration::from_secs(10);
    loop {
        let (status, v) = client.post_frame(&id, &d.load(0).unwrap(), None).await;
        if status == 200 {
            break;
        }
        assert!(std::time::Instant::now() < deadline, "{status} {v}");
        tokio::time::sleep(std::time::Duration::from_millis(100)).await;
    }
    // Two subscribers; a third is refused.
    let url = format!("{}/api/v1/sessions/{id}/events", client.base);
    let a = client.http.get(&url).send().await.unwrap();
    let b = client.http.get(&url).send().await.unwrap();
    assert_eq!((a.status().as_u16(), b.status().as_u16()), (200, 200));
    let third = client.http.get(&url).send().await.unwrap();
    assert_eq!(third.status(), 503);
    drop((a, b));
    let (_, metrics) = (0, client.http.get(format!("{}/metrics", client.base)).send().await.unwrap());
    let text = metrics.text().await.unwrap();
    assert!(text.contains("zing3d_overloaded_total 2"), "{text}");
    server.stop().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn queries_with_a_vlm_beyond_the_cap_get_503_rather_than_a_thread_each() {
    // Item 21: `serve` started one OS thread per `vlm: true` query with no limit (300 queries, 308
    // threads). A VLM that never answers holds the one slot.
    let _serial = crate::serial().await;
    let silent = std::net::TcpListener::bind("127.0.0.1:0").unwrap();
    let vlm_addr = silent.local_addr().unwrap();
    let tmp = tempfile::tempdir().unwrap();
    let mut c = config(&tmp.path().join("store"));
    c.vlm = zing3d_vlm::VlmConfig::default()
        .resolve(&zing3d_vlm::VlmOverrides {
            backend: Some("openai".into()),
            base_url: Some(format!("http://{vlm_addr}/v1")),
            model: Some("qwen2.5-vl".into()),
            no_cache: true,
            ..Default::default()
        })
        .unwrap();
    c.limits.max_vlm_queries = 1;
    // The session maps with replayed answers; only queries use the silent VLM.
    let replay = crate::replay_vlm();
    c.backends = Some(std::sync::Arc::new(move |r: &zing3d_server::BackendRequest<'_>| {
        zing3d_server::default_backend(&replay, r).map_err(Into::into)
    }));
    let server = start(c).await;
    let client = Client::new(server.addr, None);
    let read = zing3d_datasets::ReadOptions { stride: 5, max_frames: Some(10), ..Default::default() };
    let d = zing3d_datasets::open(&living_room(), &read).unwrap();
    let up = d.world_up().up();
    let id = client.frames_session(&d.load(0).unwrap(), [up.x, up.y, up.z], 10, 1).await;
    for i in 0..10 {
        assert_eq!(client.post_frame(&id, &d.load(i).unwrap(), None).await.0, 200);
    }
    client.post_json(&format!("/api/v1/sessions/{id}/finish"), &json!({})).await;
    client.wait_state(&id, "done", 120).await;
    let path = format!("/api/v1/sessions/{id}/query");
    let body = json!({"query": "go near the sofa", "vlm": true});
    // The first query waits on the silent VLM (its client gives up; the server's call goes on); the
    // next finds the slot taken.
    let deadline = std::time::Instant::now() + std::time::Duration::from_secs(20);
    let (status, v) = loop {
        let sent =
            tokio::time::timeout(std::time::Duration::from_secs(1), client.post_json(&path, &body)).await;
        match sent {
            Ok((status, v)) if status == 503 || std::time::Instant::now() > deadline => break (status, v),
            Ok(_) | Err(_) => assert!(std::time::Instant::now() < deadline, "no query was refused"),
        }
    };
    assert_eq!(status, 503, "{v}");
    assert!(v.to_string().contains("queries with a VLM are in flight"), "{v}");
    // A query without the VLM still answers.
    let (_, g) = client.get(&format!("/api/v1/sessions/{id}/graph")).await;
    let label = g["graph"]["objects"][0]["label"].as_str().unwrap().to_owned();
    let (status, v) = client.post_json(&path, &json!({"query": format!("go near the {label}")})).await;
    assert_eq!(status, 200, "{v}");
    server.stop().await;
    drop(silent);
}
