"""zing3d: open-vocabulary, incremental 3D scene graphs from posed RGB-D frames and vision-language
models, from Python.

>>> import zing3d
>>> scene = zing3d.synth("scene", seed=1, rooms=2, frames=40)      # a synthetic scene, offline
>>> graph = zing3d.build(scene.path, vlm="sim")                    # its graph, simulated VLM
>>> answer = graph.query("go near the sofa", pose=[1.0, 1.0, 1.2])
>>> graph.plot(query=answer)                                       # a top-down figure

The same engine and outputs as the ``zing3d`` command line; see the README and docs/python.md.
"""

from __future__ import annotations

import json
import os
import tempfile
import warnings
from dataclasses import dataclass
from typing import Any, Dict, Iterator, Optional, Tuple, Union

from . import _native, habitat
from ._graph import Doorway, Floor, Object, QueryResult, Relation, Room, SceneGraph, Stair
from ._mapper import _VLM_OPTIONS as _MAPPER_VLM_OPTIONS
from ._mapper import Intrinsics, Mapper
from ._progress import Bar
from .errors import (
    ArgumentError,
    ArrayError,
    BuildError,
    DatasetError,
    EngineError,
    Error,
    EvalError,
    GraphError,
    QueryError,
    SynthError,
    VlmError,
)

__version__: str = _native.__version__

__all__ = [
    "build",
    "synth",
    "evaluate",
    "load",
    "Dataset",
    "SyntheticScene",
    "SceneGraph",
    "Object",
    "Room",
    "Doorway",
    "Floor",
    "Stair",
    "Relation",
    "QueryResult",
    "Mapper",
    "Intrinsics",
    "habitat",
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

PathLike = Union[str, "os.PathLike[str]"]

# build() takes the Mapper's VLM options but sim_dataset (the dataset it builds is the simulator's).
_VLM_OPTIONS = tuple(o for o in _MAPPER_VLM_OPTIONS if o != "sim_dataset")


def build(
    dataset: PathLike,
    vlm: Optional[str] = None,
    chunk: int = 10,
    stride: int = 1,
    out: Optional[PathLike] = None,
    progress: bool = True,
    *,
    start: int = 0,
    end: Optional[int] = None,
    max_frames: Optional[int] = None,
    lenient: bool = False,
    format: Optional[str] = None,
    grounding: Optional[str] = None,
    mapping_config: Optional[PathLike] = None,
    resume: bool = False,
    viewer: bool = True,
    bag: Optional[Dict[str, Any]] = None,
    frames_per_call: Union[int, str, None] = None,
    max_image_side: Union[int, str, None] = None,
    from_graph: Optional[PathLike] = None,
    **vlm_options: Any,
) -> SceneGraph:
    """Builds the 3D scene graph of a dataset folder, as ``zing3d build`` does: the same engine,
    checkpoints and outputs (``graph.json``, ``run_report.json``, ``index.html``, ``map.yaml``) in
    ``out`` (default: a new temporary folder, kept; ``SceneGraph.out_dir`` names it).

    ``vlm``: ``"sim"`` (a synthetic dataset's simulated VLM), ``"replay:DIR"`` (recorded answers),
    ``"gemini"`` or ``"openai"`` (keys from the environment or ``vlm_config``). ``vlm_options``:
    ``base_url``, ``model``, ``concurrency``, ``no_cache``, ``vlm_config`` (a TOML file),
    ``sim_noise``, ``sim_seed``. ``bag``: for a ROS 2 bag, the options ``zing3d build``'s bag flags
    give (``color_topic``, ``depth_topic``, ``camera_info_topic``, ``world_frame``, ``camera_frame``,
    ``pose_topic``, ``sync_tolerance_ms``, ``camera_axes``). ``frames_per_call``: how many of a chunk's
    frames the VLM is sent, chosen by the surface they cover, or ``"all"`` (default: the token curve's
    choice, every frame for a replay); ``max_image_side``: the longest side of the images sent, pixels,
    or ``"full"`` (default 1024), as ``zing3d build``'s flags (docs/vlm.md, "Tokens"). ``from_graph``:
    an earlier build's output folder (or its ``graph.json``) this dataset continues as the next visit
    of the same scene, as ``zing3d build --from`` (docs/mapping.md). Chunks whose VLM call failed are left out with a warning; a build
    where none could be applied raises :class:`BuildError`. The GIL is released while it runs.
    """
    unknown = sorted(set(vlm_options) - set(_VLM_OPTIONS))
    if unknown:
        raise TypeError(f"build() got unexpected keyword arguments {unknown}; VLM options are {list(_VLM_OPTIONS)}")
    out_dir = os.fspath(out) if out is not None else tempfile.mkdtemp(prefix="zing3d-build-")
    opts = dict(vlm_options)
    if opts.get("vlm_config") is not None:
        opts["vlm_config"] = os.fspath(opts["vlm_config"])
    bar = Bar("building", "chunks") if progress else None

    def on_progress(kind: str, a: int, b: int, failed: bool) -> None:
        if bar is None:
            return
        if kind == "start":
            bar.start(a, b)
        else:
            bar.update(a + 1, f"{b} objects")

    try:
        native, summary_json = _native.build(
            os.fspath(dataset),
            out_dir,
            vlm=vlm,
            chunk=int(chunk),
            stride=int(stride),
            start=int(start),
            end=end,
            max_frames=max_frames,
            lenient=lenient,
            format=format,
            grounding=grounding,
            mapping_config=None if mapping_config is None else os.fspath(mapping_config),
            resume=resume,
            viewer=viewer,
            progress=on_progress if progress else None,
            bag=None if bag is None else json.dumps(bag),
            frames_per_call=frames_per_call,
            max_image_side=max_image_side,
            from_graph=None if from_graph is None else os.fspath(from_graph),
            **opts,
        )
    finally:
        if bar is not None:
            bar.close()
    summary = json.loads(summary_json)
    if summary.get("chunks_failed"):
        reasons = "; ".join(summary.get("failures", [])[:3])
        warnings.warn(
            f"zing3d: {summary['chunks_failed']} of {summary['chunks']} chunks failed ({reasons}); the graph holds the others",
            RuntimeWarning,
            stacklevel=2,
        )
    return SceneGraph(native, out_dir=out_dir, summary=summary)


def load(path: PathLike) -> SceneGraph:
    """Reads a ``graph.json`` (see :meth:`SceneGraph.load`)."""
    return SceneGraph.load(path)


@dataclass(frozen=True)
class SyntheticScene:
    """A synthetic scene written by :func:`synth`: a dataset folder with exact ``truth.json``."""

    path: str
    frames: int
    rooms: int
    objects: int
    objects_seen: int

    @property
    def truth(self) -> str:
        """Its ``truth.json``."""
        return os.path.join(self.path, "truth.json")


def synth(
    out: Optional[PathLike] = None,
    seed: int = 1,
    rooms: int = 4,
    frames: Optional[int] = None,
    width: int = 640,
    height: int = 480,
    hfov_deg: float = 70.0,
    depth_noise: bool = True,
    progress: bool = True,
    floors: int = 1,
    door_widths: Union[float, Tuple[float, float]] = 0.9,
    open_plan: bool = False,
) -> SyntheticScene:
    """Renders a synthetic multi-room scene (as ``zing3d synth``): RGB-D frames along a trajectory,
    instance images and exact truth, into ``out`` (default: a new temporary folder). Build it with
    ``vlm="sim"``; score the graph with :func:`evaluate` against ``scene.truth``.

    ``floors`` is 1 or 2 (two storeys joined by a staircase); ``frames`` defaults to 150 per storey.
    ``door_widths`` is one width or a ``(min, max)`` range in metres (0.6 to 1.2) each door's width is
    drawn from; ``open_plan`` makes one pair of rooms per storey one open space (``zing3d synth
    --open-plan``)."""
    lo, hi = (door_widths, door_widths) if isinstance(door_widths, (int, float)) else door_widths
    frames = 150 * int(floors) if frames is None else frames
    out_dir = os.fspath(out) if out is not None else tempfile.mkdtemp(prefix="zing3d-synth-")
    bar = Bar("rendering", "frames") if progress else None
    started = [False]

    def on_progress(done: int, total: int) -> None:
        if bar is None:
            return
        if not started[0]:
            bar.start(total, 0)
            started[0] = True
        bar.update(done)

    try:
        s = json.loads(
            _native.synth(
                out_dir, seed=int(seed), rooms=int(rooms), frames=int(frames), width=int(width), height=int(height),
                hfov_deg=float(hfov_deg), depth_noise=bool(depth_noise), progress=on_progress if progress else None,
                floors=int(floors), door_widths=(float(lo), float(hi)), open_plan=bool(open_plan),
            )
        )
    finally:
        if bar is not None:
            bar.close()
    return SyntheticScene(path=str(s["dir"]), frames=s["frames"], rooms=s["rooms"], objects=s["objects"], objects_seen=s["objects_seen"])


def evaluate(graph: Union[SceneGraph, PathLike], truth: Optional[PathLike] = None, inventory: Optional[PathLike] = None) -> Dict[str, Any]:
    """Scores a graph (a :class:`SceneGraph` or a ``graph.json`` path) against a synthetic scene's
    exact truth (``truth``: its ``truth.json`` or folder) or a reviewer inventory (``inventory``).
    Returns the dict of ``zing3d eval --json``. With ``truth``, the simulator's chunk precision is
    read from ``sim_report.json`` beside a built graph when there is one."""
    if (truth is None) == (inventory is None):
        raise ArgumentError("evaluate(): give exactly one of truth= or inventory=")
    g = graph if isinstance(graph, SceneGraph) else SceneGraph.load(graph)
    if inventory is not None:
        return json.loads(g._native.evaluate_inventory(os.fspath(inventory)))
    sim_precision = None
    report_dir = g.out_dir if isinstance(graph, SceneGraph) else os.path.dirname(os.fspath(graph))
    if report_dir:
        sim_report = os.path.join(report_dir, "sim_report.json")
        if os.path.isfile(sim_report):
            with open(sim_report, encoding="utf-8") as f:
                value = json.load(f).get("chunk_precision")
            sim_precision = float(value) if isinstance(value, (int, float)) else None
    return json.loads(g._native.evaluate_truth(os.fspath(truth), sim_chunk_precision=sim_precision))


class Dataset:
    """A dataset folder opened by zing3d's readers (Replica, 7-Scenes, 3DMatch, ICL/Redwood, TUM,
    ScanNet, Habitat dumps, the manifest, ROS 2 bags): its index without decoding, and frames as numpy
    arrays. ``bag`` takes a ROS 2 bag's options, as :func:`build`.

    ``info`` holds the layout, ``intrinsics``, ``world_up``, the depth storage and per frame its
    ``name``, ``timestamp``, files and ``world_from_camera`` (4x4, OpenCV camera axes)."""

    def __init__(
        self,
        path: PathLike,
        format: Optional[str] = None,
        stride: int = 1,
        start: int = 0,
        end: Optional[int] = None,
        max_frames: Optional[int] = None,
        lenient: bool = False,
        bag: Optional[Dict[str, Any]] = None,
    ) -> None:
        import numpy as np

        self._native = _native.Dataset(
            os.fspath(path),
            format=format,
            stride=stride,
            start=start,
            end=end,
            max_frames=max_frames,
            lenient=lenient,
            bag=None if bag is None else json.dumps(bag),
        )
        self.info: Dict[str, Any] = json.loads(self._native.info())
        for f in self.info["frames"]:
            if f["world_from_camera"] is not None:
                f["world_from_camera"] = np.asarray(f["world_from_camera"], dtype=np.float64).reshape(4, 4)
        self.intrinsics = Intrinsics.of(self.info["intrinsics"])
        self.world_up = tuple(self.info["world_up"])

    def __len__(self) -> int:
        return len(self._native)

    def __getitem__(self, index: int) -> Dict[str, Any]:
        """Frame ``index`` decoded: ``name``, ``timestamp``, ``color`` (H x W x 3 uint8), ``depth``
        (H x W float32 metres, 0 = none), ``world_from_camera`` (4 x 4)."""
        if index < 0:
            index += len(self)
        return self._native.frame(index)

    def __iter__(self) -> Iterator[Dict[str, Any]]:
        for i in range(len(self)):
            yield self[i]
