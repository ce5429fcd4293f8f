//! Fewer VLM tokens per scene: a frame budget and a smaller image side reach the model (here the
//! simulator, which reads the sizes it is handed), the frames not sent still serve the engine, and the
//! run report counts what was sent.

use std::sync::{Arc, Mutex};

use zing3d_pipeline::{BuildOptions, FramesPerCall};
use zing3d_synth::{SimProfile, SimVlm, SynthConfig, write_dataset};
use zing3d_vlm::{BoxConvention, BoxFuture, VlmBackend, VlmCall, VlmReply};

/// One call as the model was handed it: frame names and the images' sent sizes.
type Call = (Vec<String>, Vec<(u32, u32)>);

/// The simulator, recording every call.
#[derive(Debug)]
struct Recording {
    sim: SimVlm,
    calls: Mutex<Vec<Call>>,
}

impl VlmBackend for Recording {
    fn name(&self) -> &str {
        self.sim.name()
    }
    fn model(&self) -> &str {
        self.sim.model()
    }
    fn box_convention(&self) -> BoxConvention {
        self.sim.box_convention()
    }
    fn wants_images(&self) -> bool {
        false
    }
    fn cacheable(&self) -> bool {
        false
    }
    fn call<'a>(&'a self, call: &'a VlmCall) -> BoxFuture<'a, zing3d_vlm::Result<VlmReply>> {
        let sizes = call.image_sizes.iter().map(|s| (s.sent_width_px, s.sent_height_px)).collect();
        self.calls.lock().unwrap().push((call.frame_names.clone(), sizes));
        self.sim.call(call)
    }
}

fn build(
    dataset: &std::path::Path,
    out: &std::path::Path,
    frames: Option<FramesPerCall>,
    side: u32,
) -> (Arc<Recording>, zing3d_pipeline::RunReport, zing3d_graph::SceneGraph) {
    let backend = Arc::new(Recording {
        sim: SimVlm::open(dataset, SimProfile::with_noise(1.0, 0)).unwrap(),
        calls: Mutex::new(Vec::new()),
    });
    let mut file = zing3d_vlm::VlmConfig::default();
    file.image.max_long_side_px = side;
    let vlm = file.resolve_sim().unwrap();
    let options = BuildOptions {
        backend: Some(Arc::clone(&backend) as Arc<dyn VlmBackend>),
        write_viewer: false,
        frames_per_call: frames,
        ..BuildOptions::new(dataset.to_path_buf(), out.to_path_buf(), vlm)
    };
    let summary = zing3d_pipeline::build(&options, &mut |_| {}).unwrap();
    let report: zing3d_pipeline::RunReport =
        serde_json::from_str(&std::fs::read_to_string(&summary.report_path).unwrap()).unwrap();
    let graph =
        zing3d_graph::SceneGraph::from_json_str(&std::fs::read_to_string(&summary.graph_path).unwrap())
            .unwrap();
    (backend, report, graph)
}

#[test]
fn a_frame_budget_and_a_smaller_side_reach_the_model_and_cut_its_tokens() {
    let root = tempfile::tempdir().unwrap();
    let dataset = root.path().join("dataset");
    let cfg =
        SynthConfig { seed: 2, rooms: 2, frames: 40, width: 320, height: 240, ..SynthConfig::default() };
    write_dataset(&cfg, &dataset, &mut |_, _| {}).unwrap();

    let (all, all_report, all_graph) = build(&dataset, &root.path().join("all"), Some(FramesPerCall::All), 0);
    let (cut, cut_report, cut_graph) =
        build(&dataset, &root.path().join("cut"), Some(FramesPerCall::Budget(3)), 160);

    // Every frame, at its own size, in every call of the first run.
    let all_calls = all.calls.lock().unwrap().clone();
    assert_eq!(all_calls.len(), 4);
    for (names, sizes) in &all_calls {
        assert_eq!(names.len(), 10);
        assert!(sizes.iter().all(|&s| s == (320, 240)), "{sizes:?}");
    }
    // At most three frames, at 160 px, in the second; the report names them, chunk by chunk.
    let cut_calls = cut.calls.lock().unwrap().clone();
    assert_eq!(cut_calls.len(), 4);
    for ((names, sizes), chunk) in cut_calls.iter().zip(&cut_report.chunks) {
        assert!((1..=3).contains(&names.len()), "{names:?}");
        assert!(sizes.iter().all(|&s| s == (160, 120)), "{sizes:?}");
        assert_eq!(chunk.frames.len(), 10, "the chunk keeps its frames");
        assert_eq!(chunk.frames_sent.as_ref(), Some(names));
        assert!(names.iter().all(|n| chunk.frames.contains(n)));
    }
    let (a, c) = (all_report.vlm.totals, cut_report.vlm.totals);
    assert_eq!(c.images, cut_calls.iter().map(|(n, _)| n.len()).sum::<usize>());
    assert!(
        c.input_image_tokens * 3 <= a.input_image_tokens,
        "{} vs {}",
        c.input_image_tokens,
        a.input_image_tokens
    );
    assert!(c.input_tokens < a.input_tokens && c.output_tokens < a.output_tokens, "{c:?} vs {a:?}");
    assert!(a.tokens_estimated && c.tokens_estimated, "a simulator's tokens are estimates");
    // The graph is still built, from fewer views.
    assert!(
        cut_graph.num_objects() >= all_graph.num_objects() / 2,
        "{} vs {}",
        cut_graph.num_objects(),
        all_graph.num_objects()
    );
}
