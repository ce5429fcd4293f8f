//! Integration tests of zing3d-vlm (one test binary).

#![allow(clippy::unwrap_used)]

mod backends;
mod check;
mod custom;
mod limits;
mod replay;
mod runner;
mod server;
mod tokens;

use std::sync::Arc;

use zing3d_vlm::{
    ChunkFrame, ChunkRequest, ResolvedVlmConfig, RunOptions, TransportConfig, VlmConfig, VlmOverrides,
    VlmRunner,
};

pub use zing3d_testdata::data_dir;

/// A chunk of `n` synthetic frames named `cII_fJ`.
pub fn synthetic_chunk(chunk_index: usize, n: usize, w: u32, h: u32) -> ChunkRequest {
    let frames = (0..n)
        .map(|j| {
            let img = image::RgbImage::from_fn(w, h, |x, y| {
                image::Rgb([
                    (x * 255 / w.max(1)) as u8,
                    (y * 255 / h.max(1)) as u8,
                    (chunk_index * 37 + j * 11) as u8,
                ])
            });
            ChunkFrame { name: format!("c{chunk_index:02}_f{j}"), image: Arc::new(img) }
        })
        .collect();
    ChunkRequest { chunk_index, frames }
}

/// A valid answer (Gemini convention) with two objects seen in every frame; object 1's label
/// carries `tag` so tests can tell answers apart.
pub fn answer(n_frames: usize, tag: &str) -> String {
    // Written by hand so the key order is that of the format (tests cut answers at fixed places).
    let boxes = |y0: u32, x0: u32| {
        (0..n_frames)
            .map(|f| format!(r#"{{"frame": {f}, "box_2d": [{y0}, {x0}, {}, {}]}}"#, y0 + 300, x0 + 400))
            .collect::<Vec<_>>()
            .join(", ")
    };
    let frames = (0..n_frames).map(|f| format!("\"f{f}\"")).collect::<Vec<_>>().join(", ");
    format!(
        r#"{{"frames": [{frames}], "room_type": "kitchen", "objects": [
{{"id": 1, "label": "chair {tag}", "description": "a wooden chair", "category": "furniture", "room_type": "kitchen", "boxes": [{}]}},
{{"id": 2, "label": "table", "description": "a round table", "category": "furniture", "room_type": "kitchen", "boxes": [{}]}}],
"relations": [{{"subject": 1, "predicate": "next to", "object": 2}}]}}"#,
        boxes(100, 100),
        boxes(500, 400)
    )
}

/// Transport settings that keep tests fast.
pub fn fast_transport() -> TransportConfig {
    TransportConfig {
        connect_timeout_s: 2.0,
        request_timeout_s: 10.0,
        max_retries: 3,
        backoff_initial_ms: 10,
        backoff_max_ms: 50,
        max_retry_after_s: 5.0,
        requests_per_minute: 0,
        ..TransportConfig::default()
    }
}

/// Resolves a config for `backend` at `base_url`, with keys from the given env pairs only.
pub fn resolve(
    backend: &str,
    base_url: &str,
    model: Option<&str>,
    env: &[(&str, &str)],
    tweak: impl FnOnce(&mut VlmConfig),
) -> ResolvedVlmConfig {
    let mut cfg = VlmConfig { transport: fast_transport(), cache: false, ..VlmConfig::default() };
    tweak(&mut cfg);
    let env: Vec<(String, String)> = env.iter().map(|(k, v)| ((*k).to_owned(), (*v).to_owned())).collect();
    cfg.resolve_with_env(
        &VlmOverrides {
            backend: Some(backend.into()),
            base_url: Some(base_url.into()),
            model: model.map(Into::into),
            ..VlmOverrides::default()
        },
        &move |name| env.iter().find(|(k, _)| k == name).map(|(_, v)| v.clone()),
    )
    .unwrap()
}

/// A runner for a resolved config with explicit options.
pub fn runner(cfg: &ResolvedVlmConfig, opts: RunOptions) -> VlmRunner {
    VlmRunner::new(zing3d_vlm::build_backend(cfg).unwrap(), opts).unwrap()
}
