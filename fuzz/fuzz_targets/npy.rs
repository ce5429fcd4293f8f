//! NumPy `.npy` arrays: `parse_npy` on arbitrary bytes; an array that loads is converted with
//! `to_f32` and must have as many values as its shape says.
#![no_main]

use libfuzzer_sys::fuzz_target;

zing3d_fuzz::limited_alloc!();

fuzz_target!(init: zing3d_fuzz::init(), |data: &[u8]| {
    let parsed = zing3d_datasets::parse_npy(data);
    zing3d_fuzz::report("parse_npy", &parsed);
    let Ok(array) = parsed else {
        return;
    };
    let values = array.to_f32();
    let expected = array.shape.iter().try_fold(1usize, |acc, &d| acc.checked_mul(d));
    assert_eq!(Some(values.len()), expected, "shape {:?}", array.shape);
});
