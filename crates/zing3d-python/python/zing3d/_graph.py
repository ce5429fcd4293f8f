"""The 3D scene graph as Python sees it: objects, rooms and relations with numpy geometry, clouds,
networkx, queries, exports and a top-down plot."""

from __future__ import annotations

import json
import os
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any, Dict, List, Optional, Sequence, Tuple, Union

import numpy as np

from . import _native

if TYPE_CHECKING:  # pragma: no cover
    import networkx

PathLike = Union[str, "os.PathLike[str]"]


@dataclass(frozen=True)
class Object:
    """An object node.

    Positions are in the world frame of the poses, metres. ``bbox`` is the axis-aligned box as a
    ``2 x 3`` array ``[min, max]``; ``observations`` are the sightings (chunk, frame, pixel box).
    """

    id: int
    label: str
    category: str
    room: Optional[str]
    room_id: Optional[int]
    centroid: np.ndarray
    bbox: np.ndarray
    confidence: float
    label_votes: Dict[str, int]
    descriptions: List[str]
    observations: List[Dict[str, Any]]
    gravity_box: Optional[Dict[str, Any]] = None

    @property
    def size(self) -> np.ndarray:
        """The box's extent along x, y and z, metres."""
        return self.bbox[1] - self.bbox[0]


@dataclass(frozen=True)
class Room:
    """A room node: its type (``kitchen``), its name (``kitchen #1``), its extent as a ``2 x 3`` array
    ``[min, max]`` (``None`` before it has one), the ids of its objects, and, for a room from the
    map's floor plan, its floor outline (``N x 3``, world frame, at floor height, counter-clockwise
    seen from above) and floor area in square metres (``None`` for a room known only from the VLM),
    and the storey it is on (``floor``: 0 the lowest; ``None`` without a floor layer)."""

    id: int
    name: str
    room_type: str
    extent: Optional[np.ndarray]
    objects: List[int]
    polygon: Optional[np.ndarray] = None
    area_m2: Optional[float] = None
    floor: Optional[int] = None


@dataclass(frozen=True)
class Floor:
    """A storey: its index (0 the lowest), its floor's height along the world's up axis, its ceiling's
    (``None`` when not seen), its traversability map file (relative to graph.json, ``None`` when none
    was written) and the ids of its rooms."""

    index: int
    height_m: float
    ceiling_m: Optional[float]
    map: Optional[str]
    rooms: List[int]


@dataclass(frozen=True)
class Stair:
    """A flight of stairs the cameras took between two storeys (``floors``: lower, upper): its foot on
    the lower floor and its head on the upper one (world frame), and how often it was climbed."""

    floors: Tuple[int, int]
    bottom: np.ndarray
    top: np.ndarray
    traversals: int


@dataclass(frozen=True)
class Doorway:
    """A doorway between two rooms (ids, smaller first): its middle (world frame, at floor height),
    its width in metres, and how often the cameras went through from one room to the other."""

    rooms: Tuple[int, int]
    position: np.ndarray
    width_m: float
    traversals: int


@dataclass(frozen=True)
class Relation:
    """A relation edge ``source -> target`` with its predicates ("on top of", "next to"),
    centroid distance and closest-point distance in metres, and whether the geometric check
    contradicted every predicate."""

    source: int
    target: int
    predicates: List[str]
    distance_m: Optional[float]
    closest_distance_m: Optional[float]
    contradicted: bool
    details: List[Dict[str, Any]] = field(default_factory=list)


@dataclass(frozen=True)
class QueryResult:
    """The answer to a navigation query: the goal (an object, or a room for "go to the kitchen":
    ``goal_kind``), where to go (a free floor point facing it, when a map is known), the path there
    from the pose (``N x 3``, world frame), the objects kept besides the goal (at most ``max``), the
    relations among them, and the query's room and relation constraints with whether the goal meets
    them (``warnings`` says so when nothing does)."""

    query: str
    ranker: str
    goal: Dict[str, Any]
    target: Optional[Dict[str, Any]]
    path: np.ndarray
    path_length_m: Optional[float]
    rooms_on_path: List[str]
    kept: List[Dict[str, Any]]
    relations: List[Dict[str, Any]]
    prompt_tokens: int
    warnings: List[str]
    constraints: List[Dict[str, Any]] = field(default_factory=list)
    #: The storeys the path goes through, in order, when it changes storey over the stairs.
    floors_on_path: List[int] = field(default_factory=list)
    raw: Dict[str, Any] = field(repr=False, default_factory=dict)

    @property
    def goal_id(self) -> int:
        """The goal's id: an object id, or a room id when ``goal_kind`` is ``"room"``."""
        return int(self.goal["id"])

    @property
    def goal_kind(self) -> str:
        """``"object"`` or ``"room"``."""
        return str(self.goal.get("kind") or "object")

    @property
    def kept_ids(self) -> List[int]:
        return [int(k["id"]) for k in self.kept]

    @classmethod
    def _from_json(cls, text: str) -> "QueryResult":
        d = json.loads(text)
        path = np.asarray(d.get("path") or [], dtype=np.float64).reshape(-1, 3)
        return cls(
            query=d["query"],
            ranker=d["ranker"],
            goal=d["goal"],
            target=d.get("target"),
            path=path,
            path_length_m=d.get("path_length_m"),
            rooms_on_path=list(d.get("rooms_on_path") or []),
            kept=list(d.get("kept") or []),
            relations=list(d.get("relations") or []),
            prompt_tokens=int(d.get("prompt_tokens") or 0),
            warnings=list(d.get("warnings") or []),
            constraints=list(d.get("constraints") or []),
            floors_on_path=[int(k) for k in d.get("floors_on_path") or []],
            raw=d,
        )

    def __str__(self) -> str:
        g = self.goal
        room = f" in {g['room']}" if g.get("room") else ""
        kind = "room " if self.goal_kind == "room" else ""
        room = "" if kind else room
        lines = [f"goal: {kind}#{g['id']} {g['label']!r}{room} (score {g['score']:.2f})"]
        if self.target:
            x, y, z = self.target["position"]
            lines.append(f"target: ({x:.2f}, {y:.2f}, {z:.2f}), {self.target['distance_to_goal_m']:.2f} m from the goal")
        if self.path_length_m is not None:
            lines.append(f"path: {len(self.path)} points, {self.path_length_m:.2f} m")
        kept = ", ".join("#{} {}".format(k["id"], k["label"]) for k in self.kept)
        lines.append(f"kept: {kept or 'none'}")
        lines += [f"warning: {w}" for w in self.warnings]
        return "\n".join(lines)


def _box(d: Optional[Dict[str, Any]]) -> Optional[np.ndarray]:
    if not d:
        return None
    return np.array([d["min"], d["max"]], dtype=np.float64)


def _finite(x: Any) -> Optional[float]:
    return None if x is None else float(x)


class SceneGraph:
    """A 3D scene graph: ``building -> rooms -> objects``, with relation edges.

    Get one from :func:`zing3d.build`, :meth:`zing3d.Mapper.graph` or :meth:`SceneGraph.load`.
    """

    def __init__(self, native: "_native.Graph", out_dir: Optional[str] = None, summary: Optional[Dict[str, Any]] = None):
        self._native = native
        #: The build's output folder (graph.json, run_report.json, index.html, map.yaml), when built.
        self.out_dir = out_dir
        #: The build's summary (chunks applied and failed, counts, files, wall time), when built.
        self.summary = summary or {}
        data = json.loads(native.to_json())
        self.world_up = np.asarray(data["world_up"], dtype=np.float64)
        rooms = [
            Room(
                id=int(r["id"]),
                name=r.get("name") or "",
                room_type=r.get("room_type") or "",
                extent=_box(r.get("extent")),
                objects=[int(o) for o in r.get("objects") or []],
                polygon=(
                    np.asarray(r["region"]["polygon"], dtype=np.float64).reshape(-1, 3)
                    if r.get("region")
                    else None
                ),
                area_m2=_finite(r["region"].get("area_m2")) if r.get("region") else None,
                floor=None if r.get("floor") is None else int(r["floor"]),
            )
            for r in data.get("rooms") or []
        ]
        doorways = [
            Doorway(
                rooms=(int(e["source"]), int(e["target"])),
                position=np.asarray(e["doorway"]["position"], dtype=np.float64),
                width_m=float(e["doorway"]["width_m"]),
                traversals=int(e.get("traversals") or 0),
            )
            for e in data.get("room_edges") or []
            if e.get("doorway")
        ]
        floors = [
            Floor(
                index=int(f["index"]),
                height_m=float(f["height_m"]),
                ceiling_m=_finite(f.get("ceiling_m")),
                map=f.get("map"),
                rooms=[int(r) for r in f.get("rooms") or []],
            )
            for f in data.get("floors") or []
        ]
        stairs = [
            Stair(
                floors=(int(s["floors"][0]), int(s["floors"][1])),
                bottom=np.asarray(s["bottom"], dtype=np.float64),
                top=np.asarray(s["top"], dtype=np.float64),
                traversals=int(s.get("traversals") or 0),
            )
            for s in data.get("stairs") or []
        ]
        room_names = {r.id: r.name for r in rooms}
        objects = []
        for o in data.get("objects") or []:
            room_id = o.get("room_id")
            objects.append(
                Object(
                    id=int(o["id"]),
                    label=o["label"],
                    category=o.get("category") or "",
                    room=room_names.get(room_id) if room_id is not None else None,
                    room_id=None if room_id is None else int(room_id),
                    centroid=np.asarray(o["centroid"], dtype=np.float64),
                    bbox=_box(o["bbox"]),
                    confidence=float(o.get("confidence") or 0.0),
                    label_votes=dict(o.get("label_votes") or {}),
                    descriptions=list(o.get("descriptions") or []),
                    observations=list(o.get("observations") or []),
                    gravity_box=o.get("gravity_box"),
                )
            )
        relations = []
        for e in data.get("edges") or []:
            details = list(e.get("predicate_details") or [])
            contradicted = bool(details) and all(d.get("status") == "contradicted" for d in details)
            relations.append(
                Relation(
                    source=int(e["source"]),
                    target=int(e["target"]),
                    predicates=list(e.get("predicates") or []),
                    distance_m=_finite(e.get("distance_m")),
                    closest_distance_m=_finite(e.get("closest_distance_m")),
                    contradicted=contradicted,
                    details=details,
                )
            )
        #: Rooms, in id order.
        self.rooms: List[Room] = rooms
        #: Doorways between rooms from the map's floor plan, in room order.
        self.doorways: List[Doorway] = doorways
        #: The storeys, lowest first (empty without a floor layer).
        self.floors: List[Floor] = floors
        #: Stairs between storeys.
        self.stairs: List[Stair] = stairs
        #: Objects, in id order.
        self.objects: List[Object] = objects
        #: Every relation, those the geometric check contradicted included (``Relation.contradicted``).
        self.all_relations: List[Relation] = relations
        self._by_id = {o.id: o for o in objects}

    # -- access ---------------------------------------------------------------------------------
    @property
    def relations(self) -> List[Relation]:
        """Relations with a predicate the geometry does not contradict (what the exports hold)."""
        return [r for r in self.all_relations if not r.contradicted]

    def object(self, object_id: int) -> Object:
        """The object with this id (``KeyError`` when there is none)."""
        return self._by_id[int(object_id)]

    def find(self, label: str) -> List[Object]:
        """Objects whose label contains ``label`` (any case)."""
        needle = label.lower()
        return [o for o in self.objects if needle in o.label.lower()]

    def points(self, object_id: int) -> np.ndarray:
        """An object's points, world frame, metres: an ``N x 3`` float32 array."""
        return self._native.points(int(object_id))

    def colors(self, object_id: int) -> Optional[np.ndarray]:
        """An object's point colours, ``N x 3`` uint8 sRGB, or ``None`` when it has none."""
        return self._native.colors(int(object_id))

    @property
    def has_map(self) -> bool:
        """Whether a traversability map is known (queries then give targets and paths)."""
        return self._native.has_map

    def __len__(self) -> int:
        return len(self.objects)

    def __repr__(self) -> str:
        return f"<zing3d.SceneGraph: {len(self.objects)} objects, {len(self.rooms)} rooms, {len(self.relations)} relations>"

    # -- files ----------------------------------------------------------------------------------
    @classmethod
    def load(cls, path: PathLike) -> "SceneGraph":
        """Reads a ``graph.json`` (and the traversability map it names, when there is one)."""
        return cls(_native.Graph.load(os.fspath(path)))

    @classmethod
    def from_json(cls, text: str) -> "SceneGraph":
        """A graph from the text of a ``graph.json`` (without a map)."""
        return cls(_native.Graph.from_json(text))

    def to_json(self, clouds: bool = True, pretty: bool = False) -> str:
        """The graph's versioned JSON (what ``load`` reads back)."""
        return self._native.to_json(clouds=clouds, pretty=pretty)

    def save(self, path: PathLike) -> None:
        """Writes the graph's JSON, clouds included (atomically: a crash leaves the old file or the new)."""
        self._native.save(os.fspath(path))

    def export(self, fmt: str, path: PathLike, include_contradicted: bool = False, original_colors: bool = False) -> None:
        """Writes ``fmt``: ``json``, ``graphml`` (networkx, yEd, Gephi), ``node-link`` (networkx JSON),
        ``dot`` (Graphviz), ``ply`` (clouds and boxes) or ``html`` (the self-contained viewer page)."""
        self._native.export(fmt, os.fspath(path), include_contradicted=include_contradicted, original_colors=original_colors)

    def viewer_html(self) -> str:
        """The viewer page, one self-contained HTML string (``IPython.display.HTML`` shows it)."""
        return self._native.viewer_html()

    # -- networkx -------------------------------------------------------------------------------
    def to_networkx(self, include_contradicted: bool = False) -> "networkx.DiGraph":
        """The graph as a ``networkx.DiGraph``: nodes ``building``, ``floor:N`` (with a floor layer),
        ``room:N`` and ``object:N`` with their attributes; ``contains`` links down the hierarchy,
        relation links between objects (``predicates``, ``distance_m``) and ``stairs`` links between
        storeys (``bottom``, ``top``, ``traversals``). Needs ``networkx``."""
        try:
            import networkx as nx
        except ImportError as e:  # pragma: no cover - depends on the environment
            raise ImportError("to_networkx() needs networkx: pip install networkx (or zing3d[graph])") from e
        data = json.loads(self._native.node_link(include_contradicted=include_contradicted))
        try:
            return nx.node_link_graph(data, edges="links")
        except TypeError:  # networkx before 3.4
            return nx.node_link_graph(data)

    # -- queries and scores ---------------------------------------------------------------------
    def query(
        self,
        text: str,
        pose: Optional[Sequence[float]] = None,
        max: int = 8,
        robot_radius: Optional[float] = None,
        vlm: Optional[str] = None,
        sim_dataset: Optional[PathLike] = None,
        sim_noise: float = 1.0,
        sim_seed: int = 0,
    ) -> QueryResult:
        """A navigation query ("go near the sofa"): the goal and at most ``max`` relevant objects;
        with ``pose`` (the robot's ``x, y, z``, world frame) and a map, where to go and the path there.

        ``vlm`` is ``None`` or ``"offline"`` (the ranker, no network), ``"gemini"``/``"openai"`` (keys
        from the environment), or ``"sim"`` with ``sim_dataset``."""
        p = None
        if pose is not None:
            arr = np.asarray(pose, dtype=np.float64).reshape(-1)
            if arr.size not in (3, 4):
                raise _errors().ArgumentError(f"pose: x, y, z (and an ignored yaw), got {arr.size} numbers")
            p = [float(v) for v in arr[:3]]
        text_json = self._native.query(
            text,
            pose=p,
            max=int(max),
            robot_radius=robot_radius,
            vlm=vlm,
            sim_dataset=None if sim_dataset is None else os.fspath(sim_dataset),
            sim_noise=float(sim_noise),
            sim_seed=int(sim_seed),
        )
        return QueryResult._from_json(text_json)

    def evaluate(self, truth: Optional[PathLike] = None, inventory: Optional[PathLike] = None) -> Dict[str, Any]:
        """See :func:`zing3d.evaluate`."""
        from . import evaluate

        return evaluate(self, truth=truth, inventory=inventory)

    # -- plot -----------------------------------------------------------------------------------
    def plot(self, ax: Any = None, query: Optional[QueryResult] = None, labels: bool = True, relations: bool = True) -> Any:
        """A top-down matplotlib figure of the rooms, object boxes, labels and relations (and the path
        of ``query`` when given). Returns the axes. Needs ``matplotlib``."""
        from ._plot import plot

        return plot(self, ax=ax, query=query, labels=labels, relations=relations)


def _errors():
    from . import errors

    return errors
