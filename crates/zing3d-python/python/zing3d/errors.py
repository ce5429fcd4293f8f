"""The errors zing3d raises. Every one is a subclass of :class:`Error`."""

from __future__ import annotations

__all__ = [
    "Error",
    "DatasetError",
    "VlmError",
    "EngineError",
    "BuildError",
    "GraphError",
    "QueryError",
    "EvalError",
    "SynthError",
    "ArrayError",
    "ArgumentError",
]


class Error(Exception):
    """The base class of every zing3d error."""


class DatasetError(Error):
    """A dataset that does not open, or a frame that cannot be read."""


class VlmError(Error):
    """A VLM backend that cannot be set up (a missing API key, a bad URL, a replay folder without answers)."""


class EngineError(Error):
    """The engine failed, or its settings are invalid."""


class BuildError(Error):
    """A build that cannot go on: checkpoints, outputs, a resume with other settings, no chunk applied."""


class GraphError(Error):
    """A graph that cannot be read, written or exported."""


class QueryError(Error):
    """A query that cannot be answered (an empty graph, a simulator without its dataset)."""


class EvalError(Error):
    """An evaluation whose reference files cannot be read."""


class SynthError(Error):
    """A synthetic scene that cannot be written."""


class ArrayError(Error, ValueError):
    """A numpy array of the wrong dtype, shape or memory layout; the message says what was expected."""


class ArgumentError(Error, ValueError):
    """An argument out of its range (a negative radius, an unknown format name, a missing depth scale)."""
