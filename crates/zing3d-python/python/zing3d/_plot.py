"""A top-down figure of a scene graph for notebooks: rooms, object boxes, labels, relations, and a
query's path."""

from __future__ import annotations

from typing import TYPE_CHECKING, Any, Optional, Tuple

import numpy as np

if TYPE_CHECKING:  # pragma: no cover
    from ._graph import QueryResult, SceneGraph


def plane_axes(up: np.ndarray) -> Tuple[np.ndarray, np.ndarray, str, str]:
    """Two horizontal unit axes (right-handed with ``up``) and their names, for looking down ``up``."""
    up = np.asarray(up, dtype=np.float64)
    up = up / np.linalg.norm(up)
    named = {(0, 0, 1): ("x", "y"), (0, 1, 0): ("x", "-z"), (0, -1, 0): ("x", "z"), (0, 0, -1): ("x", "-y")}
    key = tuple(int(round(v)) for v in up)
    if np.allclose(up, key, atol=1e-6) and key in named:
        e1 = np.array([1.0, 0.0, 0.0])
        e2 = np.cross(up, e1)
        n1, n2 = named[key]
        return e1, e2, n1 + " (m)", n2 + " (m)"
    helper = np.array([1.0, 0.0, 0.0]) if abs(up[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    e1 = helper - up * up.dot(helper)
    e1 /= np.linalg.norm(e1)
    e2 = np.cross(up, e1)
    return e1, e2, "horizontal 1 (m)", "horizontal 2 (m)"


def _rect(box: np.ndarray, e1: np.ndarray, e2: np.ndarray) -> Tuple[float, float, float, float]:
    corners = np.array([[box[i][0], box[j][1], box[k][2]] for i in (0, 1) for j in (0, 1) for k in (0, 1)])
    a, b = corners @ e1, corners @ e2
    return float(a.min()), float(b.min()), float(a.max() - a.min()), float(b.max() - b.min())


def plot(graph: "SceneGraph", ax: Any = None, query: Optional["QueryResult"] = None, labels: bool = True, relations: bool = True) -> Any:
    try:
        import matplotlib.pyplot as plt
        from matplotlib.patches import Rectangle
    except ImportError as e:  # pragma: no cover - depends on the environment
        raise ImportError("plot() needs matplotlib: pip install matplotlib (or zing3d[plot])") from e
    if ax is None:
        _, ax = plt.subplots(figsize=(9, 7))
    e1, e2, n1, n2 = plane_axes(graph.world_up)
    cmap = plt.get_cmap("tab20")
    for i, room in enumerate(graph.rooms):
        if room.extent is None:
            continue
        x, y, w, h = _rect(room.extent, e1, e2)
        ax.add_patch(Rectangle((x, y), w, h, facecolor=cmap(2 * i % 20 + 1), alpha=0.18, edgecolor="0.4", linewidth=1.0, linestyle="--"))
        ax.text(x + 0.05, y + h - 0.05, room.name, va="top", ha="left", fontsize=9, color="0.25", weight="bold")
    centre = {o.id: (float(o.centroid @ e1), float(o.centroid @ e2)) for o in graph.objects}
    if relations:
        for r in graph.relations:
            if r.source in centre and r.target in centre:
                (x0, y0), (x1, y1) = centre[r.source], centre[r.target]
                ax.plot([x0, x1], [y0, y1], color="0.55", linewidth=0.6, zorder=1)
                if labels and r.predicates:
                    ax.text((x0 + x1) / 2, (y0 + y1) / 2, r.predicates[0], fontsize=5.5, color="0.45", ha="center", va="center", zorder=2)
    goal = query.goal_id if query is not None else None
    kept = set(query.kept_ids) if query is not None else set()
    for o in graph.objects:
        x, y, w, h = _rect(o.bbox, e1, e2)
        colour = cmap((2 * o.id) % 20)
        width = 2.5 if o.id == goal else (1.6 if o.id in kept else 1.0)
        edge = "crimson" if o.id == goal else colour
        ax.add_patch(Rectangle((x, y), w, h, facecolor=colour, alpha=0.35, edgecolor=edge, linewidth=width, zorder=3))
        if labels:
            cx, cy = centre[o.id]
            ax.text(cx, cy, o.label, fontsize=6.5, ha="center", va="center", zorder=4, weight="bold" if o.id == goal else "normal")
    if query is not None:
        if len(query.path):
            ax.plot(query.path @ e1, query.path @ e2, color="crimson", linewidth=2.0, zorder=5, label="path")
            ax.plot(*(query.path[0] @ np.stack([e1, e2], 1)), marker="o", color="crimson", zorder=6, label="start")
        if query.target:
            t = np.asarray(query.target["position"], dtype=np.float64)
            ax.plot(t @ e1, t @ e2, marker="*", markersize=14, color="gold", markeredgecolor="black", zorder=6, label="target")
        ax.set_title(f"{query.query!r}: goal #{query.goal_id} {query.goal['label']}")
        ax.legend(loc="lower right", fontsize=8)
    ax.set_xlabel(n1)
    ax.set_ylabel(n2)
    ax.set_aspect("equal")
    ax.autoscale_view()
    ax.grid(True, linewidth=0.3, alpha=0.5)
    return ax
