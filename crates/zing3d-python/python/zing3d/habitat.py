"""Habitat-sim poses to zing3d's convention.

Habitat-sim's world is +Y up and its cameras use OpenGL axes (x right, y up, looking along -z);
zing3d takes ``world_from_camera`` in OpenCV camera axes (x right, y down, looking along +z). The two
camera frames differ by a half turn about x, so::

    world_from_camera_cv = world_from_camera_habitat @ diag(1, -1, -1, 1)

where ``world_from_camera_habitat`` is the sensor's position and rotation as a 4x4 matrix. Pass
``world_up=WORLD_UP`` to :class:`zing3d.Mapper` (the +Y of Habitat's world).

A typical loop::

    mapper = zing3d.Mapper(zing3d.Intrinsics.from_hfov(640, 480, 90), world_up=zing3d.habitat.WORLD_UP, vlm=...)
    obs = sim.get_sensor_observations()
    state = sim.get_agent(0).get_state().sensor_states["color_sensor"]
    mapper.add_frame(obs["color_sensor"], obs["depth_sensor"], zing3d.habitat.world_from_camera(state.position, state.rotation))
"""

from __future__ import annotations

from typing import Any, Sequence

import numpy as np

__all__ = ["WORLD_UP", "SENSOR_HEIGHT_M", "CV_FROM_GL", "quaternion_xyzw", "world_from_camera", "from_sensor_state", "from_agent_state"]

#: Habitat's world up direction.
WORLD_UP = (0.0, 1.0, 0.0)
#: Height of habitat-sim's default sensors above the agent, metres.
SENSOR_HEIGHT_M = 1.5
#: OpenGL camera axes to OpenCV camera axes (a half turn about x).
CV_FROM_GL = np.diag([1.0, -1.0, -1.0, 1.0])


def quaternion_xyzw(rotation: Any) -> np.ndarray:
    """A rotation as ``[x, y, z, w]``: from a numpy-quaternion or magnum quaternion (attributes ``w, x,
    y, z``, or ``scalar`` and ``vector``), or a sequence already in ``[x, y, z, w]`` order (what
    habitat-sim's ``quat_to_coeffs`` and its JSON states write)."""
    if all(hasattr(rotation, a) for a in ("w", "x", "y", "z")):
        q = [rotation.x, rotation.y, rotation.z, rotation.w]
    elif hasattr(rotation, "scalar") and hasattr(rotation, "vector"):
        v = rotation.vector
        q = [v[0], v[1], v[2], rotation.scalar]
    else:
        q = list(np.asarray(rotation, dtype=np.float64).reshape(-1))
    q = np.asarray(q, dtype=np.float64)
    if q.shape != (4,) or not np.all(np.isfinite(q)) or np.linalg.norm(q) < 1e-12:
        from .errors import ArgumentError

        raise ArgumentError(f"rotation: expected a quaternion (w, x, y, z attributes, or [x, y, z, w]), got {rotation!r}")
    return q / np.linalg.norm(q)


def _rotation_matrix(xyzw: np.ndarray) -> np.ndarray:
    x, y, z, w = xyzw
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
            [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
            [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
        ]
    )


def world_from_camera(position: Sequence[float], rotation: Any) -> np.ndarray:
    """The 4x4 ``world_from_camera`` in OpenCV camera axes of a Habitat sensor at ``position`` (its
    world position, metres) with ``rotation`` (see :func:`quaternion_xyzw`)."""
    p = np.asarray(position, dtype=np.float64).reshape(-1)
    if p.shape != (3,) or not np.all(np.isfinite(p)):
        from .errors import ArgumentError

        raise ArgumentError(f"position: expected three finite numbers, got {position!r}")
    gl = np.eye(4)
    gl[:3, :3] = _rotation_matrix(quaternion_xyzw(rotation))
    gl[:3, 3] = p
    return gl @ CV_FROM_GL


def from_sensor_state(state: Any) -> np.ndarray:
    """:func:`world_from_camera` of a habitat-sim ``SixDOFPose`` / sensor state (``.position``,
    ``.rotation``)."""
    return world_from_camera(state.position, state.rotation)


def from_agent_state(state: Any, sensor: str = "color_sensor", sensor_height_m: float = SENSOR_HEIGHT_M) -> np.ndarray:
    """:func:`world_from_camera` of a sensor of a habitat-sim ``AgentState``: its
    ``sensor_states[sensor]`` when the state has them, else the agent's position raised by
    ``sensor_height_m`` with the agent's rotation (habitat-sim's default sensor placement)."""
    sensors = getattr(state, "sensor_states", None)
    if sensors:
        return from_sensor_state(sensors[sensor])
    p = np.asarray(state.position, dtype=np.float64).reshape(-1).copy()
    p[1] += sensor_height_m
    return world_from_camera(p, state.rotation)
