//! Concurrency benchmark: a local OpenAI-compatible server answers every call after a fixed delay
//! L; a run of `CHUNKS` chunks at concurrency `K` must take at most 1.15 x ceil(CHUNKS/K) x L.
//!
//! Run: `cargo bench -p zing3d-vlm --bench concurrency`.

#![allow(clippy::unwrap_used, clippy::print_stdout)]

#[allow(dead_code)]
#[path = "../tests/it/server.rs"]
mod server;

use std::sync::Arc;
use std::time::{Duration, Instant};

use server::{Api, MockReply, MockServer, ServerSpec};
use zing3d_vlm::{ChunkFrame, ChunkRequest, RunOptions, VlmConfig, VlmOverrides, VlmRunner};

/// Server delay per call, L.
const DELAY: Duration = Duration::from_millis(200);
/// Chunks per run.
const CHUNKS: usize = 20;
/// Calls in flight.
const CONCURRENCY: usize = 4;
/// Frames per chunk.
const FRAMES_PER_CHUNK: usize = 5;
/// Frame size, in pixels.
const FRAME_SIZE_PX: (u32, u32) = (640, 480);
/// Allowed overhead over the ideal ceil(CHUNKS/K) x L.
const BOUND_FACTOR: f64 = 1.15;

fn chunk(chunk_index: usize) -> ChunkRequest {
    let (w, h) = FRAME_SIZE_PX;
    let frames = (0..FRAMES_PER_CHUNK)
        .map(|j| ChunkFrame {
            name: format!("c{chunk_index:02}_f{j}"),
            image: Arc::new(image::RgbImage::from_fn(w, h, |x, y| {
                image::Rgb([(x % 256) as u8, (y % 256) as u8, ((chunk_index * 7 + j) % 256) as u8])
            })),
        })
        .collect();
    ChunkRequest { chunk_index, frames }
}

fn answer(n: usize) -> String {
    let boxes: Vec<String> =
        (0..n).map(|f| format!(r#"{{"frame": {f}, "box_2d": [100, 100, 400, 500]}}"#)).collect();
    format!(
        r#"{{"room_type": "office", "objects": [{{"id": 1, "label": "desk", "description": "a desk", "category": "furniture", "room_type": "office", "boxes": [{}]}}], "relations": []}}"#,
        boxes.join(", ")
    )
}

fn run(server: &MockServer, concurrency: usize) -> (Duration, usize) {
    let cfg = VlmConfig { cache: false, concurrency, ..VlmConfig::default() }
        .resolve_with_env(
            &VlmOverrides {
                backend: Some("openai".into()),
                base_url: Some(server.base_url.clone()),
                model: Some("bench-model".into()),
                ..VlmOverrides::default()
            },
            &|_| None,
        )
        .unwrap();
    let runner = VlmRunner::new(
        zing3d_vlm::build_backend(&cfg).unwrap(),
        RunOptions { concurrency, ..RunOptions::default() },
    )
    .unwrap();
    let requests: Vec<ChunkRequest> = (0..CHUNKS).map(chunk).collect();
    let start = Instant::now();
    let report = runner.run(requests, |_| {});
    let elapsed = start.elapsed();
    assert_eq!(report.chunks_ok, CHUNKS, "{:?}", report.failed);
    (elapsed, server.max_in_flight())
}

fn main() {
    let spec = || ServerSpec { decode_images: false, ..ServerSpec::openai("bench-model", None) };
    let server = MockServer::start(spec(), |r| {
        MockReply::ok(Api::OpenAi, &answer(r.frame_names.len())).delayed(DELAY)
    });
    let l = DELAY.as_secs_f64();
    let waves = CHUNKS.div_ceil(CONCURRENCY) as f64;
    let (elapsed, max_in_flight) = run(&server, CONCURRENCY);
    let ideal = waves * l;
    let ratio = elapsed.as_secs_f64() / ideal;
    println!(
        "concurrency benchmark: {CHUNKS} chunks x {FRAMES_PER_CHUNK} frames of {}x{}, L = {} ms",
        FRAME_SIZE_PX.0,
        FRAME_SIZE_PX.1,
        DELAY.as_millis()
    );
    println!("  K = {CONCURRENCY}: elapsed {:.3} s, max in flight {max_in_flight}", elapsed.as_secs_f64());
    println!(
        "  bound {BOUND_FACTOR} x {waves} x L = {:.3} s; ratio elapsed / ({waves} x L) = {ratio:.3}",
        BOUND_FACTOR * ideal
    );
    println!("  sequential estimate {CHUNKS} x L = {:.3} s", CHUNKS as f64 * l);
    let server_seq = MockServer::start(spec(), |r| {
        MockReply::ok(Api::OpenAi, &answer(r.frame_names.len())).delayed(DELAY)
    });
    let (seq, _) = run(&server_seq, 1);
    println!(
        "  K = 1 measured: {:.3} s (ratio to {CHUNKS} x L: {:.3})",
        seq.as_secs_f64(),
        seq.as_secs_f64() / (CHUNKS as f64 * l)
    );
    assert!(ratio <= BOUND_FACTOR, "concurrency bound missed: ratio {ratio:.3} > {BOUND_FACTOR}");
    println!("  PASS: ratio {ratio:.3} <= {BOUND_FACTOR}");
}
