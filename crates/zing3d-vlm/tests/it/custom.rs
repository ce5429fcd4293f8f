//! A backend written outside the crate (as the simulated VLM of a later issue will be).

use std::sync::Arc;

use zing3d_vlm::{BoxConvention, BoxFuture, RunOptions, VlmBackend, VlmCall, VlmReply, VlmRunner};

use crate::{answer, synthetic_chunk};

/// Answers every chunk from its index; panics on chunk 1 to show a broken backend cannot hang or
/// abort the run.
#[derive(Debug)]
struct Simulated;

impl VlmBackend for Simulated {
    fn name(&self) -> &str {
        "simulated"
    }

    fn model(&self) -> &str {
        "sim-1"
    }

    fn box_convention(&self) -> BoxConvention {
        BoxConvention::GeminiYxyx1000
    }

    fn wants_images(&self) -> bool {
        false
    }

    fn call<'a>(&'a self, call: &'a VlmCall) -> BoxFuture<'a, zing3d_vlm::Result<VlmReply>> {
        Box::pin(async move {
            assert!(call.chunk_index != 1, "simulated backend bug");
            Ok(VlmReply {
                text: answer(call.frame_names.len(), &format!("sim{}", call.chunk_index)),
                tokens: Default::default(),
                http_requests: 0,
                request_bytes: 0,
            })
        })
    }
}

#[test]
fn custom_backend_runs_and_a_panicking_chunk_is_recorded() {
    let runner =
        VlmRunner::new(Arc::new(Simulated), RunOptions { concurrency: 2, ..RunOptions::default() }).unwrap();
    let (outcomes, report) = runner.run_collect((0..4).map(|i| synthetic_chunk(i, 2, 32, 32)));
    assert_eq!(outcomes.iter().map(|o| o.chunk_index).collect::<Vec<_>>(), vec![0, 1, 2, 3]);
    assert_eq!(outcomes[2].result.as_ref().unwrap().objects[0].label, "chair sim2");
    let failure = outcomes[1].result.as_ref().unwrap_err();
    assert!(failure.reason.contains("panic"), "{}", failure.reason);
    assert_eq!(report.chunks_ok, 3);
    assert_eq!(report.backend, "simulated");
}
