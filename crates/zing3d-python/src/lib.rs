//! The zing3d Python package's extension module, `zing3d._native`: the Rust crates behind the
//! Python API of `python/zing3d` (which users import; this module is its private half).
//!
//! - `build`, `synth`, `Dataset` (`build.rs`): a dataset through a VLM into a graph, as `zing3d
//!   build` does; synthetic scenes; any supported dataset's frames as numpy arrays.
//! - `Mapper` (`mapper.rs`): frames streamed as numpy arrays; chunks go through the VLM and the
//!   engine on a worker thread, in order.
//! - `Graph` (`graph.rs`): a scene graph held in Rust: JSON, exports, clouds as numpy arrays,
//!   queries, evaluation.
//!
//! Every error is raised as a class of `zing3d.errors` (`errors.rs`); the GIL is released while
//! mapping, querying and evaluating.

// Python functions take keyword arguments; their Rust halves take them one by one.
#![allow(clippy::too_many_arguments)]

use pyo3::prelude::*;

mod arrays;
mod build;
mod errors;
mod graph;
mod mapper;
mod vlm;

#[pymodule]
fn _native(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    m.add_function(wrap_pyfunction!(build::build, m)?)?;
    m.add_function(wrap_pyfunction!(build::synth, m)?)?;
    m.add_class::<build::NativeDataset>()?;
    m.add_class::<graph::NativeGraph>()?;
    m.add_class::<mapper::NativeMapper>()?;
    Ok(())
}
