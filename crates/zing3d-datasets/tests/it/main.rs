//! Integration tests over the real sample data in `../shared/data` (one test binary).
#![allow(clippy::unwrap_used)] // a test or bench fails loudly on a broken fixture

mod bad_input;
mod habitat;
mod layouts;
mod reprojection;
mod samples;

use zing3d_datasets::{Dataset, Frame, ReadOptions};
use zing3d_geometry::reprojection_residuals;

pub use zing3d_testdata::data_dir;

pub fn open(name: &str) -> Dataset {
    open_with(name, &ReadOptions::default())
}

pub fn open_with(name: &str, options: &ReadOptions) -> Dataset {
    let path = data_dir().join(name);
    zing3d_datasets::open(&path, options).unwrap_or_else(|e| panic!("cannot open {}: {e}", path.display()))
}

pub fn median(mut v: Vec<f32>) -> f32 {
    assert!(!v.is_empty(), "no residuals");
    let mid = v.len() / 2;
    *v.select_nth_unstable_by(mid, f32::total_cmp).1
}

/// Median depth reprojection error from frame `a` into frame `b`, metres, and the number of pixels compared.
pub fn reprojection_median(a: &Frame, b: &Frame) -> (f32, usize) {
    let r = reprojection_residuals(
        &a.depth,
        &a.intrinsics,
        &a.world_from_camera,
        &b.depth,
        &b.intrinsics,
        &b.world_from_camera,
        2,
    )
    .expect("reprojection");
    let n = r.len();
    (median(r), n)
}
