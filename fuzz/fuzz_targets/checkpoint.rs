//! Pipeline checkpoints: `parse_checkpoint` on arbitrary bytes (a resumed build reads them
//! back from disk). The graph of a checkpoint that loads must save again.
#![no_main]

use libfuzzer_sys::fuzz_target;

zing3d_fuzz::limited_alloc!();

fuzz_target!(init: zing3d_fuzz::init(), |data: &[u8]| {
    let parsed = zing3d_pipeline::parse_checkpoint(data);
    zing3d_fuzz::report("parse_checkpoint", &parsed);
    if let Ok(checkpoint) = parsed {
        // The graph of a checkpoint that loads is saved again by the next checkpoint.
        let _ = checkpoint
            .graph
            .to_json_string(&zing3d_graph::SaveOptions::default())
            .expect("a loaded graph saves");
    }
});
