//! Depth files: `decode_depth` on arbitrary bytes with the default `ImageLimits`. The first byte
//! picks the encoding (and is not part of the file):
//!
//! | first byte % 4 | encoding |
//! |---|---|
//! | 0 | 16-bit PNG (any image format), millimetres |
//! | 1 | 16-bit PNG, TUM units (5000 per metre) and 65535 as "no depth" (7-Scenes) |
//! | 2 | `.npy`, millimetres for integer arrays |
//! | 3 | `.npy`, Replica units (6553.5 per metre) |
//!
//! A decoded image must respect the limits and hold width x height values, none negative.
#![no_main]

use libfuzzer_sys::fuzz_target;
use zing3d_datasets::{DepthEncoding, ImageLimits};

zing3d_fuzz::limited_alloc!();

fuzz_target!(init: zing3d_fuzz::init(), |data: &[u8]| {
    let Some((&selector, file)) = data.split_first() else {
        return;
    };
    let encoding = match selector % 4 {
        0 => DepthEncoding::Integer { units_per_metre: 1000.0, invalid: None },
        1 => DepthEncoding::Integer { units_per_metre: 5000.0, invalid: Some(u16::MAX) },
        2 => DepthEncoding::Npy { units_per_metre: 1000.0 },
        _ => DepthEncoding::Npy { units_per_metre: 6553.5 },
    };
    let limits = ImageLimits::default();
    let decoded = zing3d_datasets::decode_depth(file, encoding, &limits);
    zing3d_fuzz::report(format_args!("decode_depth {encoding:?}"), &decoded);
    if let Ok(depth) = decoded {
        assert!(depth.width() <= limits.max_dimension && depth.height() <= limits.max_dimension);
        assert_eq!(depth.as_slice().len(), depth.width() as usize * depth.height() as usize);
        let _ = depth.stats();
    }
});
