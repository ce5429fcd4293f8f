//! Point-cloud files: `read_ply` on arbitrary bytes (ASCII and binary PLY headers and bodies).
//! A cloud that loads is written again with `write_ply` and must read back with the same size.
#![no_main]

use libfuzzer_sys::fuzz_target;

zing3d_fuzz::limited_alloc!();

fuzz_target!(init: zing3d_fuzz::init(), |data: &[u8]| {
    let loaded = zing3d_geometry::read_ply(data);
    zing3d_fuzz::report("read_ply", &loaded);
    let Ok(cloud) = loaded else {
        return;
    };
    let mut out = Vec::new();
    zing3d_geometry::write_ply(&mut out, &cloud, &["fuzz"]).expect("a loaded cloud writes");
    let again = zing3d_geometry::read_ply(&out[..]).expect("a written cloud reads back");
    assert_eq!(again.points.len(), cloud.points.len());
});
