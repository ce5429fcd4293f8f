//! Errors as Python sees them: every error is an instance of a class of `zing3d.errors` (all
//! subclasses of `zing3d.Error`), whose message is the Rust error with its causes.

use pyo3::prelude::*;

/// Which class of `zing3d.errors` an error is raised as.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Kind {
    /// A dataset that does not open, a frame that cannot be read.
    Dataset,
    /// A VLM backend that cannot be set up, or its settings.
    Vlm,
    /// The engine (mapping) failed or its settings are invalid.
    Engine,
    /// A build (checkpoints, outputs, resume).
    Build,
    /// A graph that cannot be read, written or exported.
    Graph,
    /// A query that cannot be answered.
    Query,
    /// An evaluation's reference files.
    Eval,
    /// A synthetic scene.
    Synth,
    /// A numpy array of the wrong dtype, shape or layout (also a `ValueError`).
    Array,
    /// An argument out of its range (also a `ValueError`).
    Argument,
}

impl Kind {
    /// The class name in `zing3d.errors`.
    fn class(self) -> &'static str {
        match self {
            Self::Dataset => "DatasetError",
            Self::Vlm => "VlmError",
            Self::Engine => "EngineError",
            Self::Build => "BuildError",
            Self::Graph => "GraphError",
            Self::Query => "QueryError",
            Self::Eval => "EvalError",
            Self::Synth => "SynthError",
            Self::Array => "ArrayError",
            Self::Argument => "ArgumentError",
        }
    }
}

/// An error of `kind` with `message`.
pub fn error(kind: Kind, message: impl Into<String>) -> PyErr {
    let message = message.into();
    Python::attach(|py| {
        let class = py.import("zing3d.errors").and_then(|m| m.getattr(kind.class()));
        match class.and_then(|c| c.call1((message,))) {
            Ok(instance) => PyErr::from_value(instance),
            Err(e) => e,
        }
    })
}

/// A Rust error and its causes, as one line (`outer: cause: root`).
pub fn chain(e: &dyn std::error::Error) -> String {
    let mut text = e.to_string();
    let mut source = e.source();
    while let Some(s) = source {
        let s_text = s.to_string();
        if !text.contains(&s_text) {
            text = format!("{text}: {s_text}");
        }
        source = s.source();
    }
    text
}

/// `Result<T, E>` to `PyResult<T>` with the error raised as `kind`.
pub trait OrRaise<T> {
    /// The error as `kind`.
    fn or_raise(self, kind: Kind) -> PyResult<T>;
}

impl<T, E: std::error::Error> OrRaise<T> for Result<T, E> {
    fn or_raise(self, kind: Kind) -> PyResult<T> {
        self.map_err(|e| error(kind, chain(&e)))
    }
}
