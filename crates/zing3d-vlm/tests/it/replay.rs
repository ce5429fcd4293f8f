//! Replay of the recorded reference answers of icl_livingroom1 on the real frames.

use std::sync::Arc;

use zing3d_vlm::{ChunkFrame, ChunkRequest, SceneGraph2d, VlmConfig, VlmOverrides, VlmRunner};

use crate::data_dir;

fn reference_dir() -> std::path::PathBuf {
    data_dir().join("icl_livingroom1/reference_2dsg")
}

/// The chunks of the reference: every 5th frame 00000..00210, in chunks of 10.
fn reference_chunks() -> Vec<ChunkRequest> {
    let images = data_dir().join("icl_livingroom1/image");
    let names: Vec<String> = (0..=210).step_by(5).map(|i| format!("{i:05}")).collect();
    names
        .chunks(10)
        .enumerate()
        .map(|(chunk_index, names)| ChunkRequest {
            chunk_index,
            frames: names
                .iter()
                .map(|n| {
                    let path = images.join(format!("{n}.jpg"));
                    let img = image::open(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
                    ChunkFrame { name: n.clone(), image: Arc::new(img.to_rgb8()) }
                })
                .collect(),
        })
        .collect()
}

#[test]
fn reference_files_deserialize_as_the_format() {
    for i in 0..5 {
        let path = reference_dir().join(format!("chunk_{i:02}.json"));
        let text = std::fs::read_to_string(&path).unwrap();
        let g: SceneGraph2d =
            serde_json::from_str(&text).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
        assert!(!g.objects.is_empty());
        assert_eq!(g.room_type, "living room");
    }
}

#[test]
fn replay_loads_all_reference_chunks_and_normalises_boxes() {
    let backend = format!("replay:{}", reference_dir().display());
    // Caching on, with a directory of its own (and no environment, so nothing else is looked up).
    let cache = tempfile::tempdir().unwrap();
    let settings =
        VlmConfig { cache: true, cache_dir: Some(cache.path().to_owned()), ..VlmConfig::default() };
    let cfg = settings
        .resolve_with_env(&VlmOverrides { backend: Some(backend), ..VlmOverrides::default() }, &|_| None)
        .unwrap();
    // The cache directory resolves as for any backend...
    assert_eq!(cfg.cache_dir.as_deref(), Some(cache.path()));
    // ...but the runner opens no cache for a replay (its answers are files already).
    let runner = VlmRunner::from_config(&cfg).unwrap();
    assert!(runner.options().cache.is_none(), "replay is never cached");
    let (outcomes, report) = runner.run_collect(reference_chunks());
    assert_eq!(std::fs::read_dir(cache.path()).unwrap().count(), 0, "nothing was written to the cache");
    assert_eq!(report.totals.cached_calls, 0);
    assert_eq!(report.chunks, 5);
    assert!(report.failed.is_empty(), "{:?}", report.failed);
    assert!(report.warnings.is_empty(), "{:?}", report.warnings);
    let graphs: Vec<_> = outcomes.iter().map(|o| o.result.as_ref().unwrap()).collect();
    let counts: Vec<usize> = graphs.iter().map(|g| g.objects.len()).collect();
    assert_eq!(counts, vec![4, 5, 4, 3, 3]);
    let relations: Vec<usize> = graphs.iter().map(|g| g.relations.len()).collect();
    assert_eq!(relations, vec![4, 5, 4, 3, 3]);
    assert_eq!(graphs[4].frames, vec!["00200", "00205", "00210"]);

    // chunk_00 object 1 frame 0: box_2d [228, 527, 792, 954] on 640x480.
    let chair = graphs[0].object(1).unwrap();
    assert_eq!(chair.label, "white lounge chair");
    let v = &chair.views[0];
    assert_eq!(v.frame, 0);
    assert_eq!(v.box_2d, [228.0, 527.0, 792.0, 954.0]);
    assert!((v.box_px.x_min - 337.28).abs() < 1e-9, "{:?}", v.box_px);
    assert!((v.box_px.x_max - 610.56).abs() < 1e-9, "{:?}", v.box_px);
    assert!((v.box_px.y_min - 109.44).abs() < 1e-9, "{:?}", v.box_px);
    assert!((v.box_px.y_max - 380.16).abs() < 1e-9, "{:?}", v.box_px);
    for g in &graphs {
        for o in &g.objects {
            for v in &o.views {
                assert!(v.box_px.x_min >= 0.0 && v.box_px.x_max <= 640.0);
                assert!(v.box_px.y_min >= 0.0 && v.box_px.y_max <= 480.0);
            }
        }
    }
    // A replay sends nothing: its tokens are what the recorded request would cost by the Gemini rule
    // (258 per 640 x 480 frame), marked as estimates.
    let frames: usize = graphs.iter().map(|g| g.frames.len()).sum();
    assert_eq!(report.totals.input_image_tokens, 258 * frames as u64);
    assert!(report.totals.input_text_tokens > 500 * graphs.len() as u64, "{:?}", report.totals);
    assert!(report.totals.output_tokens > 0 && report.totals.tokens_estimated);
    assert_eq!(report.image_token_rule, "gemini-tiles");
    assert_eq!(report.totals.http_requests, 0);
}

#[test]
fn replay_of_a_missing_chunk_fails_that_chunk_only() {
    let dir = tempfile::tempdir().unwrap();
    std::fs::copy(reference_dir().join("chunk_00.json"), dir.path().join("chunk_00.json")).unwrap();
    let backend =
        zing3d_vlm::ReplayBackend::new(dir.path(), zing3d_vlm::BoxConvention::GeminiYxyx1000).unwrap();
    let runner = VlmRunner::new(Arc::new(backend), zing3d_vlm::RunOptions::default()).unwrap();
    let mut chunks = reference_chunks();
    chunks.truncate(2);
    let (outcomes, report) = runner.run_collect(chunks);
    assert!(outcomes[0].result.is_ok());
    let reason = &outcomes[1].result.as_ref().unwrap_err().reason;
    assert!(reason.contains("chunk_01.json"), "{reason}");
    assert_eq!(report.chunks_ok, 1);
}
