"""Streaming: frames from a robot or a simulator as numpy arrays, mapped chunk by chunk."""

from __future__ import annotations

import json
import math
import os
import warnings
from dataclasses import dataclass
from typing import Any, Dict, List, Optional, Sequence, Union

import numpy as np

from . import _native
from ._graph import SceneGraph
from .errors import ArgumentError

PathLike = Union[str, "os.PathLike[str]"]


@dataclass(frozen=True)
class Intrinsics:
    """Pinhole intrinsics of the depth image, pixels."""

    fx: float
    fy: float
    cx: float
    cy: float
    width: int
    height: int

    @classmethod
    def from_hfov(cls, width: int, height: int, hfov_deg: float) -> "Intrinsics":
        """Square pixels, centred principal point, from the horizontal field of view (Habitat's
        ``hfov``, 90 degrees by default)."""
        if not (0.0 < hfov_deg < 180.0):
            raise ArgumentError(f"hfov_deg {hfov_deg}: between 0 and 180")
        f = width / 2.0 / math.tan(math.radians(hfov_deg) / 2.0)
        return cls(f, f, (width - 1) / 2.0, (height - 1) / 2.0, int(width), int(height))

    @classmethod
    def from_matrix(cls, k: Any, width: int, height: int) -> "Intrinsics":
        """From a 3x3 camera matrix ``K``."""
        k = np.asarray(k, dtype=np.float64)
        if k.shape != (3, 3):
            raise ArgumentError(f"K: expected a 3x3 matrix, got shape {k.shape}")
        return cls(float(k[0, 0]), float(k[1, 1]), float(k[0, 2]), float(k[1, 2]), int(width), int(height))

    @classmethod
    def of(cls, value: Any) -> "Intrinsics":
        """Intrinsics from an ``Intrinsics``, a dict with ``fx, fy, cx, cy, width, height``, or a
        sequence in that order."""
        if isinstance(value, Intrinsics):
            return value
        if isinstance(value, dict):
            return cls(**{k: value[k] for k in ("fx", "fy", "cx", "cy", "width", "height")})
        v = list(value)
        if len(v) != 6:
            raise ArgumentError("intrinsics: an Intrinsics, a dict, or (fx, fy, cx, cy, width, height)")
        return cls(float(v[0]), float(v[1]), float(v[2]), float(v[3]), int(v[4]), int(v[5]))


_VLM_OPTIONS = ("base_url", "model", "concurrency", "no_cache", "vlm_config", "sim_noise", "sim_seed", "sim_dataset")


def _world_up(value: Any) -> Optional[List[float]]:
    if value is None:
        return None
    if isinstance(value, str):
        axes = {"z": [0.0, 0.0, 1.0], "+z": [0.0, 0.0, 1.0], "y": [0.0, 1.0, 0.0], "+y": [0.0, 1.0, 0.0], "-y": [0.0, -1.0, 0.0], "-z": [0.0, 0.0, -1.0]}
        if value.lower() not in axes:
            raise ArgumentError(f"world_up {value!r}: 'z', 'y', '-y', '-z' or a vector")
        return axes[value.lower()]
    v = np.asarray(value, dtype=np.float64).reshape(-1)
    if v.shape != (3,):
        raise ArgumentError(f"world_up: three numbers, got {value!r}")
    return [float(x) for x in v]


class Mapper:
    """Builds a graph from frames streamed as numpy arrays (a robot, a simulator, your own loader).

    Frames are cut into chunks of ``chunk``; each full chunk goes to the VLM and the engine on a
    worker thread, in order, while :meth:`add_frame` returns at once (it waits only when
    ``max_queued_chunks`` chunks already wait). :meth:`finish` maps the last, partial chunk and waits.

    ``vlm`` names the backend: ``"sim"`` (the simulated VLM over a synthetic dataset: give
    ``sim_dataset``; frame names must be the dataset's), ``"replay:DIR"`` (recorded answers, by
    chunk), ``"gemini"`` or ``"openai"`` (keys from ``GEMINI_API_KEY`` / ``OPENAI_API_KEY`` or
    ``vlm_config``). ``world_up`` is the world's up direction (``"z"``, ``"y"`` or a vector);
    ``None`` estimates it from the first chunk's camera poses. ``frames_per_call`` sends each chunk's
    VLM call that many of its frames, chosen by coverage (``"all"`` or ``None``: every frame); the
    answer is spread onto the chunk's other frames, and each record lists ``frames_sent``.
    """

    def __init__(
        self,
        intrinsics: Any,
        vlm: Optional[str] = None,
        chunk: int = 10,
        world_up: Any = None,
        grounding: Optional[str] = None,
        mapping_config: Optional[PathLike] = None,
        max_queued_chunks: int = 2,
        frames_per_call: Union[int, str, None] = None,
        **vlm_options: Any,
    ) -> None:
        unknown = sorted(set(vlm_options) - set(_VLM_OPTIONS))
        if unknown:
            raise TypeError(f"Mapper() got unexpected keyword arguments {unknown}; VLM options are {list(_VLM_OPTIONS)}")
        k = Intrinsics.of(intrinsics)
        opts = dict(vlm_options)
        for key in ("vlm_config", "sim_dataset"):
            if opts.get(key) is not None:
                opts[key] = os.fspath(opts[key])
        self.intrinsics = k
        self._native = _native.Mapper(
            k.fx, k.fy, k.cx, k.cy, k.width, k.height,
            world_up=_world_up(world_up),
            vlm=vlm,
            chunk=int(chunk),
            grounding=grounding,
            mapping_config=None if mapping_config is None else os.fspath(mapping_config),
            max_queued_chunks=int(max_queued_chunks),
            frames_per_call=frames_per_call,
            **opts,
        )
        #: Every finished chunk's record (frames, VLM seconds, the engine's report or why it failed).
        self.chunks: List[Dict[str, Any]] = []

    def _reported(self, records: List[str]) -> List[Dict[str, Any]]:
        out = [json.loads(r) for r in records]
        for r in out:
            if r.get("failed"):
                warnings.warn(f"zing3d: chunk {r['chunk_index']} failed: {r['failed']}", RuntimeWarning, stacklevel=3)
        self.chunks.extend(out)
        return out

    def add_frame(
        self,
        color: np.ndarray,
        depth: np.ndarray,
        world_from_camera: np.ndarray,
        timestamp: Optional[float] = None,
        name: Optional[str] = None,
        depth_scale: Optional[float] = None,
    ) -> List[Dict[str, Any]]:
        """Adds one frame: ``color`` ``H x W x 3`` uint8 (RGBA accepted, alpha dropped), ``depth``
        ``H x W`` float32 metres (or uint16 with ``depth_scale`` units per metre, e.g. 1000 for
        millimetres; 0 is no depth), ``world_from_camera`` a 4x4 camera-to-world pose in OpenCV camera
        axes (x right, y down, z forward), metres. ``name`` is what replays and reports use (default:
        the frame's index, ``000000``). Returns the chunks finished since the last call."""
        return self._reported(
            self._native.add_frame(color, depth, world_from_camera, depth_scale=depth_scale, timestamp=timestamp, name=name)
        )

    def finish(self) -> List[Dict[str, Any]]:
        """Maps the last, partial chunk and waits for every chunk; returns those finished since the
        last report. The mapper takes no frames after this."""
        return self._reported(self._native.finish())

    def wait(self) -> None:
        """Waits until the full chunks handed to the worker are applied."""
        self._native.wait()

    def graph(self) -> SceneGraph:
        """The graph as it stands: the chunks applied so far."""
        return SceneGraph(self._native.graph())

    @property
    def frames_added(self) -> int:
        return self._native.frames_added

    @property
    def chunks_in_flight(self) -> int:
        """Chunks handed to the worker and not finished."""
        return self._native.chunks_in_flight

    def __enter__(self) -> "Mapper":
        return self

    def __exit__(self, *exc: Any) -> None:
        if exc[0] is None:
            self.finish()
