//! Task-pruning answers of the VLM: `parse_prune_answer` on arbitrary text, against a fixed set
//! of known object ids (small ones, and a few near the ends of the `u64` range).
#![no_main]

use libfuzzer_sys::fuzz_target;

const KNOWN_IDS: [u64; 12] = [0, 1, 2, 3, 4, 5, 7, 12, 42, 1000, u64::MAX - 1, u64::MAX];

zing3d_fuzz::limited_alloc!();

fuzz_target!(init: zing3d_fuzz::init(), |data: &[u8]| {
    let text = zing3d_fuzz::text(data);
    let parsed = zing3d_vlm::parse_prune_answer(&text, &KNOWN_IDS);
    zing3d_fuzz::report("parse_prune_answer", &parsed);
    if let Ok((answer, _warnings)) = parsed {
        // What the documentation promises about a valid answer.
        assert!(KNOWN_IDS.contains(&answer.goal_object));
        assert!(answer.relevant.len() <= zing3d_vlm::MAX_RELEVANT_OBJECTS);
        for (i, r) in answer.relevant.iter().enumerate() {
            assert!(KNOWN_IDS.contains(&r.id), "unknown id {} kept", r.id);
            assert_ne!(r.id, answer.goal_object, "goal kept as relevant");
            assert!(answer.relevant[..i].iter().all(|k| k.id != r.id), "duplicate id {} kept", r.id);
        }
    }
});
