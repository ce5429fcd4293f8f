//! Dataset text files: the same text through `parse_trajectory_log_text` (Open3D
//! `trajectory.log`), `parse_tum_groundtruth` (TUM `groundtruth.txt`) and `parse_manifest`
//! (zing3d's manifest, JSON or TOML).
#![no_main]

use libfuzzer_sys::fuzz_target;

zing3d_fuzz::limited_alloc!();

fuzz_target!(init: zing3d_fuzz::init(), |data: &[u8]| {
    let text = zing3d_fuzz::text(data);
    zing3d_fuzz::report("parse_trajectory_log_text", &zing3d_datasets::parse_trajectory_log_text(&text));
    let tum = zing3d_datasets::parse_tum_groundtruth(&text);
    zing3d_fuzz::report("parse_tum_groundtruth", &tum);
    if let Ok(samples) = tum {
        // Documented: sorted by time, non-finite samples left out.
        assert!(samples.iter().all(|(t, _)| t.is_finite()));
        assert!(samples.windows(2).all(|w| w[0].0 <= w[1].0), "samples not sorted by time");
    }
    zing3d_fuzz::report("parse_manifest", &zing3d_datasets::parse_manifest(&text));
});
