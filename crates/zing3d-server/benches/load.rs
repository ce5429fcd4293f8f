//! Load benchmark of `zing3d serve`. Run: `cargo bench -p zing3d-server --bench load`
//! (`-- --sessions N` or `ZING3D_BENCH_SESSIONS=N` streams N sessions per scenario; default 5).
//!
//! The service runs in this process on 127.0.0.1 (a free port) with the replay VLM over the ICL-NUIM
//! living room's reference answers and a temporary store. Every client here is 127.0.0.1, so the
//! per-client rate limit is raised: the readers measure the service, not the limiter. One client
//! streams the living room, every 5th frame (43 frames; chunks of 10, so 5 chunks), one frame after
//! the other as a robot would, then finishes. The frames are encoded before any timing, as the
//! integration tests send them (lossless PNG colour, float32 depth, the pose, the name).
//!
//! 1. Ingest alone: frames/s while streaming, each frame's POST latency, and the time until the session
//!    is `done` (all chunks mapped).
//! 2. The same streaming while `READERS` readers loop on `GET .../graph` then `GET .../changes?since=V`
//!    (V: the version of the reader's previous graph, as a polling client has), from the session's
//!    creation until it is done: the latency of every read, and the ingest rate under that load.
//! 3. In scenario 2, `SSE_SUBSCRIBERS` subscribers of `GET .../events`: the time from a version's commit
//!    (its broadcast, seen by an in-process subscriber on its own thread) to a subscriber receiving
//!    the version's `change` event over HTTP.
//!
//! The scenarios alternate, session by session, so that drift (the store growing, the page cache, the
//! machine's other work) falls on both.

#![allow(clippy::unwrap_used, clippy::print_stdout)]

#[allow(dead_code)]
#[path = "../tests/it/client.rs"]
mod client;

use std::path::PathBuf;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

use client::Client;
use zing3d_server::{ServerConfig, Service, SessionState};

/// Every n-th frame of the living room.
const STRIDE: usize = 5;
/// Frames the stride keeps.
const EXPECTED_FRAMES: usize = 43;
/// Frames per chunk.
const CHUNK: usize = 10;
/// Concurrent readers in scenario 2.
const READERS: usize = 20;
/// SSE subscribers in scenario 2.
const SSE_SUBSCRIBERS: usize = 2;
/// Sessions per scenario unless `--sessions` or [`SESSIONS_ENV`] says otherwise.
const DEFAULT_SESSIONS: usize = 5;
const SESSIONS_ENV: &str = "ZING3D_BENCH_SESSIONS";
/// The raised rate limit, requests per second per client and burst.
const RATE_PER_S: f64 = 1e9;
const RATE_BURST: f64 = 1e9;
/// A session that is not done this long after its first frame fails the benchmark.
const DONE_TIMEOUT: Duration = Duration::from_secs(120);
/// How often the bench looks at the session's state (in process) while waiting for `done`.
const DONE_POLL: Duration = Duration::from_millis(2);

/// A session's summary as the API sends it.
fn summary_json(session: &zing3d_server::Session) -> serde_json::Value {
    serde_json::to_value(session.summary()).unwrap()
}

fn living_room() -> PathBuf {
    let dir = zing3d_testdata::dataset("icl_livingroom1");
    if !dir.join("reference_2dsg").is_dir() {
        eprintln!(
            "load bench: the sample data is missing: expected the ICL living room with its reference \
             answers at {}",
            dir.join("reference_2dsg").display()
        );
        std::process::exit(2);
    }
    dir
}

fn sessions_per_scenario() -> usize {
    let mut args = std::env::args().skip(1);
    let mut from_flag = None;
    while let Some(a) = args.next() {
        if a == "--sessions" {
            from_flag = args.next();
        } else if let Some(v) = a.strip_prefix("--sessions=") {
            from_flag = Some(v.to_owned());
        }
    }
    let text = from_flag.or_else(|| std::env::var(SESSIONS_ENV).ok());
    match text {
        None => DEFAULT_SESSIONS,
        Some(t) => match t.trim().parse::<usize>() {
            Ok(n) if n >= 1 => n,
            _ => {
                eprintln!("load bench: sessions must be a whole number of at least 1, not {t:?}");
                std::process::exit(2);
            }
        },
    }
}

/// What every session streams, encoded once.
struct Inputs {
    first: zing3d_datasets::Frame,
    world_up: [f64; 3],
    bodies: Vec<(Vec<u8>, String)>,
}

fn encode_inputs(root: &std::path::Path) -> Inputs {
    let read = zing3d_datasets::ReadOptions { stride: STRIDE, ..Default::default() };
    let dataset =
        zing3d_datasets::open(root, &read).unwrap_or_else(|e| panic!("cannot open {}: {e}", root.display()));
    let up = dataset.world_up().up();
    let frames: Vec<zing3d_datasets::Frame> = (0..dataset.len())
        .map(|i| dataset.load(i).unwrap_or_else(|e| panic!("frame {i} of {}: {e}", root.display())))
        .collect();
    assert_eq!(
        frames.len(),
        EXPECTED_FRAMES,
        "the living room changed: {} frames at stride {STRIDE}",
        frames.len()
    );
    let bodies = frames.iter().enumerate().map(|(i, f)| client::frame_body(f, Some(i as u64))).collect();
    Inputs { first: frames[0].clone(), world_up: [up.x, up.y, up.z], bodies }
}

fn replay_vlm(root: &std::path::Path) -> zing3d_vlm::ResolvedVlmConfig {
    let answers = root.join("reference_2dsg");
    zing3d_vlm::VlmConfig::default()
        .resolve(&zing3d_vlm::VlmOverrides {
            backend: Some(format!("replay:{}", answers.display())),
            no_cache: true,
            ..Default::default()
        })
        .unwrap_or_else(|e| panic!("replay VLM over {}: {e}", answers.display()))
}

/// What one streamed session measured.
#[derive(Default)]
struct SessionRun {
    /// Each frame's POST, sent to reply read.
    post: Vec<Duration>,
    /// First POST sent to the last one acknowledged.
    stream: Duration,
    /// `finish` sent to the session `done`.
    finish_to_done: Duration,
    /// First POST sent to the session `done`.
    first_post_to_done: Duration,
    graph: Vec<Duration>,
    changes: Vec<Duration>,
    read_errors: usize,
    /// Session created to readers stopped.
    read_window: Duration,
    sse: Vec<Duration>,
    /// Versions an SSE subscriber never received (or whose commit was not seen).
    sse_missing: usize,
}

#[derive(Default)]
struct ReaderLog {
    graph: Vec<Duration>,
    changes: Vec<Duration>,
    errors: usize,
}

/// `GET url`, the whole body read: the status, the `ETag` version, the body.
async fn get(http: &reqwest::Client, url: &str) -> Option<(u16, Option<u64>, Vec<u8>)> {
    let r = http.get(url).send().await.ok()?;
    let status = r.status().as_u16();
    let etag = r
        .headers()
        .get(reqwest::header::ETAG)
        .and_then(|v| v.to_str().ok())
        .and_then(|v| v.trim_matches('"').parse().ok());
    let body = r.bytes().await.ok()?.to_vec();
    Some((status, etag, body))
}

/// A polling reader: the graph, then the change since the version of its previous graph.
async fn reader(base: String, id: String, stop: Arc<AtomicBool>) -> ReaderLog {
    let http = reqwest::Client::new();
    let graph_url = format!("{base}/api/v1/sessions/{id}/graph");
    let mut log = ReaderLog::default();
    let mut seen = 0u64;
    while !stop.load(Ordering::Relaxed) {
        let t = Instant::now();
        let version = match get(&http, &graph_url).await {
            Some((200, Some(v), _)) => {
                log.graph.push(t.elapsed());
                v
            }
            _ => {
                log.errors += 1;
                tokio::time::sleep(Duration::from_millis(10)).await;
                continue;
            }
        };
        let t = Instant::now();
        match get(&http, &format!("{base}/api/v1/sessions/{id}/changes?since={seen}")).await {
            Some((200, _, _)) => log.changes.push(t.elapsed()),
            _ => log.errors += 1,
        }
        seen = version;
    }
    log
}

/// Reads `change` events until version `last`; returns when each version arrived.
async fn sse_reader(
    mut r: reqwest::Response,
    last: u64,
    deadline: tokio::time::Instant,
) -> Vec<(u64, Instant)> {
    let mut buf = String::new();
    let mut got = Vec::new();
    while got.last().is_none_or(|(v, _)| *v < last) {
        let Ok(Ok(Some(bytes))) = tokio::time::timeout_at(deadline, r.chunk()).await else { break };
        let now = Instant::now();
        buf.push_str(&String::from_utf8_lossy(&bytes));
        while let Some(end) = buf.find("\n\n") {
            let block: String = buf.drain(..end + 2).collect();
            let change =
                block.lines().any(|l| l.strip_prefix("event:").is_some_and(|e| e.trim() == "change"));
            let id = block.lines().find_map(|l| l.strip_prefix("id:").and_then(|v| v.trim().parse().ok()));
            if let (true, Some(v)) = (change, id) {
                got.push((v, now));
            }
        }
    }
    got
}

/// Streams one session (with `load` readers and subscribers or alone) and waits until it is done.
async fn stream_session(client: &Client, service: &Arc<Service>, inputs: &Inputs, load: bool) -> SessionRun {
    let created = Instant::now();
    let id = client.frames_session(&inputs.first, inputs.world_up, CHUNK, 1).await;
    let session = service.session(&id).expect("the session just created");
    let chunks = EXPECTED_FRAMES.div_ceil(CHUNK) as u64;

    // Commits, as the SSE handler sees them: the session's broadcast, on a thread of its own.
    let mut rx = session.subscribe();
    let commits = std::thread::spawn(move || {
        let mut seen = Vec::new();
        loop {
            match rx.blocking_recv() {
                Ok(zing3d_server::session::Event::Change(v, _)) => {
                    seen.push((v, Instant::now()));
                    if v >= chunks {
                        return seen;
                    }
                }
                Ok(zing3d_server::session::Event::Progress(_))
                | Err(tokio::sync::broadcast::error::RecvError::Lagged(_)) => {}
                Err(tokio::sync::broadcast::error::RecvError::Closed) => return seen,
            }
        }
    });

    let stop = Arc::new(AtomicBool::new(false));
    let mut readers = Vec::new();
    let mut subscribers = Vec::new();
    if load {
        let deadline = tokio::time::Instant::now() + DONE_TIMEOUT;
        for _ in 0..SSE_SUBSCRIBERS {
            // Connected (headers back) means subscribed: no version falls before it.
            let r = client
                .http
                .get(format!("{}/api/v1/sessions/{id}/events", client.base))
                .send()
                .await
                .expect("subscribing to events");
            assert_eq!(r.status().as_u16(), 200, "GET events");
            subscribers.push(tokio::spawn(sse_reader(r, chunks, deadline)));
        }
        for _ in 0..READERS {
            readers.push(tokio::spawn(reader(client.base.clone(), id.clone(), Arc::clone(&stop))));
        }
    }

    let frames_url = format!("/api/v1/sessions/{id}/frames");
    let mut run = SessionRun::default();
    let first = Instant::now();
    for (i, (body, boundary)) in inputs.bodies.iter().enumerate() {
        let body = body.clone();
        let t = Instant::now();
        let (status, v) = client.post_multipart(&frames_url, body, boundary).await;
        run.post.push(t.elapsed());
        assert_eq!(status, 200, "frame {i}: {v}");
    }
    run.stream = first.elapsed();
    let finish = Instant::now();
    let (status, v) =
        client.post_json(&format!("/api/v1/sessions/{id}/finish"), &serde_json::json!({})).await;
    assert_eq!(status, 202, "finish: {v}");
    loop {
        match session.state() {
            SessionState::Done => break,
            SessionState::Failed => panic!("session {id} failed: {}", summary_json(&session)),
            _ => {}
        }
        assert!(
            first.elapsed() < DONE_TIMEOUT,
            "session {id} not done after {DONE_TIMEOUT:?}: {}",
            summary_json(&session)
        );
        tokio::time::sleep(DONE_POLL).await;
    }
    run.finish_to_done = finish.elapsed();
    run.first_post_to_done = first.elapsed();
    stop.store(true, Ordering::Relaxed);
    for r in readers {
        let log = r.await.expect("a reader task");
        run.graph.extend(log.graph);
        run.changes.extend(log.changes);
        run.read_errors += log.errors;
    }
    run.read_window = created.elapsed();

    let summary = summary_json(&session);
    assert_eq!(summary["chunks_applied"], chunks, "{summary}");
    assert_eq!(summary["chunks_failed"], 0, "{summary}");

    let commits = commits.join().expect("the commit listener");
    for s in subscribers {
        let got = s.await.expect("an SSE subscriber");
        for v in 1..=chunks {
            let at = got.iter().find(|(g, _)| *g == v).map(|(_, t)| *t);
            let committed = commits.iter().find(|(c, _)| *c == v).map(|(_, t)| *t);
            match (committed, at) {
                (Some(c), Some(a)) => run.sse.push(a.saturating_duration_since(c)),
                _ => run.sse_missing += 1,
            }
        }
    }
    run
}

/// The q-quantile (nearest rank) of sorted durations, in milliseconds.
fn quantile_ms(sorted: &[Duration], q: f64) -> f64 {
    if sorted.is_empty() {
        return f64::NAN;
    }
    let rank = ((q * sorted.len() as f64).ceil() as usize).clamp(1, sorted.len());
    sorted[rank - 1].as_secs_f64() * 1e3
}

fn sorted(runs: &[SessionRun], f: impl Fn(&SessionRun) -> &Vec<Duration>) -> Vec<Duration> {
    let mut all: Vec<Duration> = runs.iter().flat_map(|r| f(r).iter().copied()).collect();
    all.sort();
    all
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    if v.is_empty() { f64::NAN } else { v[v.len() / 2] }
}

fn ingest_row(label: &str, runs: &[SessionRun]) -> f64 {
    let rates: Vec<f64> = runs.iter().map(|r| EXPECTED_FRAMES as f64 / r.stream.as_secs_f64()).collect();
    let (lo, hi) = rates.iter().fold((f64::INFINITY, 0.0f64), |(lo, hi), r| (lo.min(*r), hi.max(*r)));
    let rate = median(rates);
    let post = sorted(runs, |r| &r.post);
    let secs = |f: fn(&SessionRun) -> Duration| median(runs.iter().map(|r| f(r).as_secs_f64()).collect());
    println!(
        "{label:<22} {:>20} {:>8.1} {:>8.1} {:>8.2} {:>14.2} {:>16.2}",
        format!("{rate:.1} ({lo:.1}-{hi:.1})"),
        quantile_ms(&post, 0.5),
        quantile_ms(&post, 0.99),
        secs(|r| r.stream),
        secs(|r| r.finish_to_done),
        secs(|r| r.first_post_to_done),
    );
    rate
}

fn latency_row(label: &str, runs: &[SessionRun], f: impl Fn(&SessionRun) -> &Vec<Duration>, window_s: f64) {
    let all = sorted(runs, f);
    println!(
        "{label:<22} {:>8} {:>8.0} {:>8.1} {:>8.1} {:>8.1}",
        all.len(),
        all.len() as f64 / window_s,
        quantile_ms(&all, 0.5),
        quantile_ms(&all, 0.99),
        all.last().map_or(f64::NAN, |d| d.as_secs_f64() * 1e3),
    );
}

fn main() {
    let root = living_room();
    let sessions = sessions_per_scenario();
    let cores = std::thread::available_parallelism().map_or(1, std::num::NonZeroUsize::get);
    client::init_tls();

    let t = Instant::now();
    let inputs = encode_inputs(&root);
    let encode_s = t.elapsed().as_secs_f64();
    let mean_body_mb =
        inputs.bodies.iter().map(|(b, _)| b.len()).sum::<usize>() as f64 / inputs.bodies.len() as f64 / 1e6;

    let store = tempfile::tempdir().expect("a temporary folder for the store");
    let mut config = ServerConfig::new(replay_vlm(&root));
    config.port = 0;
    config.store_dir = store.path().join("store");
    config.limits.rate_per_s = RATE_PER_S;
    config.limits.rate_burst = RATE_BURST;
    let default_limits = zing3d_server::ServiceLimits::default();

    // The server on runtime threads of its own; the clients on theirs (the cores are shared).
    let server_rt = tokio::runtime::Builder::new_multi_thread()
        .worker_threads(cores)
        .thread_name("server")
        .enable_all()
        .build()
        .expect("the server's runtime");
    let client_rt = tokio::runtime::Builder::new_multi_thread()
        .worker_threads(cores)
        .thread_name("client")
        .enable_all()
        .build()
        .expect("the clients' runtime");
    let server = server_rt.block_on(zing3d_server::start(config)).expect("starting the service");

    println!("zing3d-server load benchmark: `cargo bench -p zing3d-server --bench load`");
    println!(
        "machine: {cores} cores, shared by the server ({cores} async workers + blocking pool + VLM workers) \
         and the clients ({cores} async workers), one process"
    );
    println!(
        "data: icl_livingroom1, every {STRIDE}th frame: {EXPECTED_FRAMES} frames of {}x{}, \
         {mean_body_mb:.2} MB each as posted (PNG colour, f32 depth; encoded in {encode_s:.1} s, before \
         timing); chunks of {CHUNK} ({} chunks); replay VLM",
        inputs.first.intrinsics.width,
        inputs.first.intrinsics.height,
        EXPECTED_FRAMES.div_ceil(CHUNK),
    );
    println!("service: http://{} (loopback), temporary SQLite store", server.addr);
    println!(
        "rate limit: raised to {RATE_PER_S:.0e} requests/s, burst {RATE_BURST:.0e} (default {}/s, burst {}) \
         so the readers are not throttled",
        default_limits.rate_per_s, default_limits.rate_burst
    );
    println!(
        "sessions: {sessions} per scenario, alternating (`-- --sessions N` or {SESSIONS_ENV}=N); \
         one client posts frames one after the other"
    );

    let (alone, loaded) = client_rt.block_on(async {
        let client = Client::new(server.addr, None);
        let (mut alone, mut loaded) = (Vec::new(), Vec::new());
        for i in 0..sessions {
            for load in [false, true] {
                let run = stream_session(&client, &server.service, &inputs, load).await;
                eprintln!(
                    "  session {}/{sessions} {}: {:.1} frames/s, done {:.2} s after the first frame{}",
                    i + 1,
                    if load { "with readers" } else { "alone       " },
                    EXPECTED_FRAMES as f64 / run.stream.as_secs_f64(),
                    run.first_post_to_done.as_secs_f64(),
                    if load {
                        format!(", {} reads", run.graph.len() + run.changes.len())
                    } else {
                        String::new()
                    },
                );
                if load { loaded.push(run) } else { alone.push(run) }
            }
        }
        (alone, loaded)
    });

    println!();
    println!(
        "{:<22} {:>20} {:>8} {:>8} {:>8} {:>14} {:>16}",
        format!("ingest, {EXPECTED_FRAMES} frames"),
        "frames/s (min-max)",
        "POST p50",
        "POST p99",
        "stream",
        "finish->done",
        "1st POST->done"
    );
    println!("{:<22} {:>20} {:>8} {:>8} {:>8} {:>14} {:>16}", "", "median", "ms", "ms", "s", "s", "s");
    let rate_alone = ingest_row("alone", &alone);
    let rate_loaded = ingest_row(&format!("{READERS} readers + {SSE_SUBSCRIBERS} SSE"), &loaded);
    println!(
        "(POST percentiles over all {} frames of a scenario; seconds are medians over sessions)",
        alone.len() * EXPECTED_FRAMES
    );
    println!("ingest under load: {:.2}x the rate alone", rate_loaded / rate_alone);

    let window_s: f64 = loaded.iter().map(|r| r.read_window.as_secs_f64()).sum();
    let errors: usize = loaded.iter().map(|r| r.read_errors).sum();
    println!();
    println!(
        "reads, {READERS} readers in a closed loop from session creation to done ({window_s:.1} s in all), \
         errors: {errors}"
    );
    println!(
        "{:<22} {:>8} {:>8} {:>8} {:>8} {:>8}",
        "request", "count", "req/s", "p50 ms", "p99 ms", "max ms"
    );
    latency_row("GET graph", &loaded, |r| &r.graph, window_s);
    latency_row("GET changes?since=V", &loaded, |r| &r.changes, window_s);

    let sse = sorted(&loaded, |r| &r.sse);
    let missing: usize = loaded.iter().map(|r| r.sse_missing).sum();
    println!();
    println!(
        "SSE `change` event, commit -> subscriber ({SSE_SUBSCRIBERS} subscribers, under the readers' load)"
    );
    println!("{:<22} {:>8} {:>8} {:>8} {:>8} {:>8}", "", "events", "missing", "p50 ms", "p99 ms", "max ms");
    println!(
        "{:<22} {:>8} {:>8} {:>8.2} {:>8.2} {:>8.2}",
        "GET events",
        sse.len(),
        missing,
        quantile_ms(&sse, 0.5),
        quantile_ms(&sse, 0.99),
        sse.last().map_or(f64::NAN, |d| d.as_secs_f64() * 1e3),
    );

    server_rt.block_on(server.stop());
}
