//! Colour files: `decode_color` on arbitrary bytes with the default `ImageLimits`. The first
//! byte picks the encoding (and is not part of the file): even = an image file (PNG, JPEG, as
//! detected from the bytes), odd = a `uint8` `.npy` array.
//!
//! A decoded image must respect the limits and hold width x height x 3 bytes.
#![no_main]

use libfuzzer_sys::fuzz_target;
use zing3d_datasets::{ColorEncoding, ImageLimits};

zing3d_fuzz::limited_alloc!();

fuzz_target!(init: zing3d_fuzz::init(), |data: &[u8]| {
    let Some((&selector, file)) = data.split_first() else {
        return;
    };
    let encoding = if selector % 2 == 0 { ColorEncoding::ImageFile } else { ColorEncoding::Npy };
    let limits = ImageLimits::default();
    let decoded = zing3d_datasets::decode_color(file, encoding, &limits);
    zing3d_fuzz::report(format_args!("decode_color {encoding:?}"), &decoded);
    if let Ok((rgb, _damage)) = decoded {
        assert!(rgb.width() <= limits.max_dimension && rgb.height() <= limits.max_dimension);
        assert_eq!(rgb.as_raw().len(), rgb.width() as usize * rgb.height() as usize * 3);
    }
});
