"""zing3d.Mapper: frames streamed as numpy arrays give the graph of a build; Habitat-style poses;
every bad array refused with a message that says what was expected."""

from __future__ import annotations

import json
import threading
import time
from types import SimpleNamespace

import numpy as np
import pytest

import zing3d
from zing3d import habitat

from conftest import DATA, ICL, ICL_ANSWERS, data_dir

Image = pytest.importorskip("PIL.Image")


def test_the_icl_frames_streamed_as_numpy_arrays_give_the_graph_of_a_build(tmp_path):
    data_dir()
    built = zing3d.build(ICL, vlm=f"replay:{ICL_ANSWERS}", stride=5, out=tmp_path / "build", progress=False)
    ds = zing3d.Dataset(ICL, stride=5)
    info = ds.info
    assert info["format"] == "open3d" and info["depth"]["kind"] == "integer"
    mapper = zing3d.Mapper(ds.intrinsics, vlm=f"replay:{ICL_ANSWERS}", world_up=ds.world_up)
    reported = []
    for f in info["frames"]:
        color = np.asarray(Image.open(f["color"]).convert("RGB"))
        depth = np.asarray(Image.open(f["depth"])).astype(np.uint16)
        reported += mapper.add_frame(
            color, depth, f["world_from_camera"], depth_scale=info["depth"]["units_per_metre"], name=f["name"], timestamp=f["timestamp"]
        )
    reported += mapper.finish()
    assert [r["chunk_index"] for r in reported] == list(range(5)) and not any(r["failed"] for r in reported)
    assert [r["frames"] for r in reported] == [[f["name"] for f in info["frames"][i : i + 10]] for i in range(0, 43, 10)]
    streamed = mapper.graph()
    assert [o.label for o in streamed.objects] == [o.label for o in built.objects]
    for a, b in zip(streamed.objects, built.objects):
        assert np.linalg.norm(a.centroid - b.centroid) < 0.01, (a.label, a.centroid, b.centroid)
    key = lambda r: (r.source, r.target, tuple(r.predicates))  # noqa: E731
    assert sorted(map(key, streamed.relations)) == sorted(map(key, built.relations))
    assert [r.name for r in streamed.rooms] == [r.name for r in built.rooms]
    assert streamed.has_map
    with pytest.raises(zing3d.EngineError, match="finished"):
        mapper.add_frame(color, depth, np.eye(4), depth_scale=1000.0)


def _quaternion_xyzw(r: np.ndarray) -> list:
    """A rotation matrix as [x, y, z, w] (what habitat-sim's quat_to_coeffs writes)."""
    w = np.sqrt(max(0.0, 1 + r[0, 0] + r[1, 1] + r[2, 2])) / 2
    x = np.copysign(np.sqrt(max(0.0, 1 + r[0, 0] - r[1, 1] - r[2, 2])) / 2, r[2, 1] - r[1, 2])
    y = np.copysign(np.sqrt(max(0.0, 1 - r[0, 0] + r[1, 1] - r[2, 2])) / 2, r[0, 2] - r[2, 0])
    z = np.copysign(np.sqrt(max(0.0, 1 - r[0, 0] - r[1, 1] + r[2, 2])) / 2, r[1, 0] - r[0, 1])
    return [x, y, z, w]


def test_a_habitat_style_stream_from_the_synthetic_renderer_maps_the_scene(scene):
    """The synthetic frames as habitat-sim would report them (a +Y-up world, OpenGL sensor axes, a
    position and an [x, y, z, w] quaternion per sensor), converted back with zing3d.habitat and
    streamed as RGBA and float32 metres: the objects of the build, rotated into Habitat's world."""
    s, built = scene
    ds = zing3d.Dataset(s.path)
    habitat_from_synth = np.eye(4)
    habitat_from_synth[:3, :3] = [[1, 0, 0], [0, 0, 1], [0, -1, 0]]  # z up -> y up
    mapper = zing3d.Mapper(ds.intrinsics, vlm="sim", sim_dataset=s.path, world_up=habitat.WORLD_UP)
    for f in ds.info["frames"]:
        sensor_gl = habitat_from_synth @ f["world_from_camera"] @ habitat.CV_FROM_GL
        state = SimpleNamespace(position=sensor_gl[:3, 3], rotation=_quaternion_xyzw(sensor_gl[:3, :3]))
        pose = habitat.from_sensor_state(state)
        assert np.allclose(pose, habitat_from_synth @ f["world_from_camera"], atol=1e-9)
        rgba = np.asarray(Image.open(f["color"]).convert("RGBA"))
        depth_m = np.asarray(Image.open(f["depth"])).astype(np.float32) / np.float32(ds.info["depth"]["units_per_metre"])
        mapper.add_frame(rgba, depth_m, pose, name=f["name"])
    mapper.finish()
    graph = mapper.graph()
    assert np.allclose(graph.world_up, habitat.WORLD_UP)
    synth_from_habitat = habitat_from_synth[:3, :3].T
    matched = 0
    for o in built.objects:
        nearest = min(graph.objects, key=lambda g: np.linalg.norm(synth_from_habitat @ g.centroid - o.centroid))
        matched += nearest.label == o.label and np.linalg.norm(synth_from_habitat @ nearest.centroid - o.centroid) < 0.05
    assert matched >= 0.9 * len(built.objects), (matched, len(built.objects))
    assert abs(len(graph.objects) - len(built.objects)) <= 2


def test_the_habitat_conversion_gives_the_poses_of_the_habitat_reader():
    data_dir()
    views = DATA / "habitat_views"
    ds = zing3d.Dataset(views)
    for f in ds.info["frames"]:
        prefix = f["name"]
        state = json.loads((views / f"{prefix}-state.json").read_text())
        agent = SimpleNamespace(position=state["pos"], rotation=state["rot"])
        assert np.allclose(habitat.from_agent_state(agent), f["world_from_camera"], atol=1e-9), prefix
        # A numpy-quaternion-like rotation (attributes w, x, y, z) is read the same.
        x, y, z, w = state["rot"]
        q = SimpleNamespace(w=w, x=x, y=y, z=z)
        assert np.allclose(habitat.from_agent_state(SimpleNamespace(position=state["pos"], rotation=q)), f["world_from_camera"])
    with pytest.raises(zing3d.ArgumentError):
        habitat.world_from_camera([0, 0, 0], [0, 0, 0, 0])


def _mapper(width=64, height=48, **kw):
    k = zing3d.Intrinsics.from_hfov(width, height, 90.0)
    return zing3d.Mapper(k, vlm=f"replay:{ICL_ANSWERS}", chunk=1000, **kw)


GOOD_COLOR = np.zeros((48, 64, 3), np.uint8)
GOOD_DEPTH = np.ones((48, 64), np.float32)
POSE = np.eye(4)


@pytest.mark.parametrize(
    "color, depth, pose, kwargs, error, words",
    [
        (GOOD_COLOR.astype(np.float32), GOOD_DEPTH, POSE, {}, zing3d.ArrayError, ["color", "uint8", "float32"]),
        (GOOD_COLOR[:, :, 0], GOOD_DEPTH, POSE, {}, zing3d.ArrayError, ["(H, W, 3)", "(48, 64)"]),
        (np.zeros((48, 64, 2), np.uint8), GOOD_DEPTH, POSE, {}, zing3d.ArrayError, ["(H, W, 3)"]),
        (np.zeros((48, 128, 3), np.uint8)[:, ::2], GOOD_DEPTH, POSE, {}, zing3d.ArrayError, ["C-contiguous", "ascontiguousarray"]),
        ([[0, 0, 0]], GOOD_DEPTH, POSE, {}, zing3d.ArrayError, ["color", "list"]),
        (GOOD_COLOR, GOOD_DEPTH.astype(np.float64), POSE, {}, zing3d.ArrayError, ["depth", "float32", "uint16", "float64"]),
        (GOOD_COLOR, GOOD_DEPTH[None], POSE, {}, zing3d.ArrayError, ["depth", "(H, W)", "(1, 48, 64)"]),
        (GOOD_COLOR, np.ones((96, 64), np.float32)[::2], POSE, {}, zing3d.ArrayError, ["depth", "C-contiguous"]),
        (GOOD_COLOR, np.ones((24, 32), np.float32), POSE, {}, zing3d.ArrayError, ["depth is 32x24", "64x48"]),
        (GOOD_COLOR, np.ones((48, 64), np.uint16), POSE, {}, zing3d.ArgumentError, ["depth_scale"]),
        (GOOD_COLOR, np.ones((48, 64), np.uint16), POSE, {"depth_scale": -1.0}, zing3d.ArgumentError, ["depth scale"]),
        (GOOD_COLOR, GOOD_DEPTH, np.eye(4)[:3], {}, zing3d.ArrayError, ["world_from_camera", "(4, 4)", "(3, 4)"]),
        (GOOD_COLOR, GOOD_DEPTH, np.eye(4, dtype=np.int64), {}, zing3d.ArrayError, ["float64", "int64"]),
        (GOOD_COLOR, GOOD_DEPTH, np.full((4, 4), np.nan), {}, zing3d.ArrayError, ["world_from_camera"]),
        (GOOD_COLOR, GOOD_DEPTH, np.diag([2.0, 2.0, 2.0, 1.0]), {}, zing3d.ArrayError, ["world_from_camera"]),
        (GOOD_COLOR, GOOD_DEPTH, POSE, {"timestamp": float("nan")}, zing3d.ArgumentError, ["timestamp"]),
    ],
)
def test_every_bad_array_is_refused_with_what_was_expected(color, depth, pose, kwargs, error, words):
    mapper = _mapper()
    with pytest.raises(error) as e:
        mapper.add_frame(color, depth, pose, **kwargs)
    assert isinstance(e.value, zing3d.Error)
    if error in (zing3d.ArrayError, zing3d.ArgumentError):
        assert isinstance(e.value, ValueError)
    for w in words:
        assert w in str(e.value), (w, str(e.value))
    # Nothing was added; a good frame still goes in.
    assert mapper.frames_added == 0
    mapper.add_frame(GOOD_COLOR, GOOD_DEPTH, POSE)
    assert mapper.frames_added == 1


def test_colour_of_another_size_and_transposed_poses_are_accepted():
    mapper = _mapper()
    mapper.add_frame(np.zeros((96, 128, 3), np.uint8), GOOD_DEPTH, np.asfortranarray(np.eye(4)))
    mapper.add_frame(GOOD_COLOR, GOOD_DEPTH, np.eye(4, dtype=np.float32))
    assert mapper.frames_added == 2


def test_bad_mapper_settings_are_refused():
    k = zing3d.Intrinsics.from_hfov(64, 48, 90.0)
    with pytest.raises(zing3d.ArgumentError):
        zing3d.Mapper(k, vlm="sim", chunk=0)
    with pytest.raises(zing3d.VlmError, match="sim_dataset"):
        zing3d.Mapper(k, vlm="sim")
    with pytest.raises(zing3d.ArgumentError):
        zing3d.Mapper(zing3d.Intrinsics(-1.0, 1.0, 32.0, 24.0, 64, 48), vlm="sim")
    with pytest.raises(zing3d.ArgumentError):
        zing3d.Mapper(k, vlm="sim", world_up=[0.0, 0.0, 0.0])
    with pytest.raises(TypeError):
        zing3d.Mapper(k, vlm="sim", colour=True)


def test_the_gil_is_released_while_a_chunk_is_mapped(scene):
    """A Python thread keeps running while the worker maps chunks and while finish() waits."""
    s, _ = scene
    ds = zing3d.Dataset(s.path, max_frames=20)
    mapper = zing3d.Mapper(ds.intrinsics, vlm="sim", sim_dataset=s.path, chunk=20, world_up="z")
    for i in range(len(ds)):
        f = ds[i]
        mapper.add_frame(f["color"], f["depth"], f["world_from_camera"], name=f["name"])
    ticks = []
    stop = threading.Event()

    def tick():
        while not stop.is_set():
            ticks.append(time.perf_counter())
            time.sleep(0.001)

    t = threading.Thread(target=tick)
    t.start()
    started = time.perf_counter()
    mapper.finish()
    took = time.perf_counter() - started
    stop.set()
    t.join()
    assert len(mapper.graph().objects) > 0
    during = [x for x in ticks if started <= x <= started + took]
    # With the GIL held for the whole chunk the thread would not tick at all.
    assert took < 0.05 or len(during) >= 0.25 * took / 0.002, (len(during), took)


def test_a_budget_of_frames_per_call_sends_the_chosen_frames_and_maps_every_chunk(scene):
    """`frames_per_call` as `zing3d.build`'s: each call gets at most that many frames (chosen by
    coverage), the record lists them, and the answer is spread onto the chunk's other frames."""
    s, built = scene
    ds = zing3d.Dataset(s.path, max_frames=30)
    mapper = zing3d.Mapper(ds.intrinsics, vlm="sim", sim_dataset=s.path, world_up="z", frames_per_call=3)
    reported = []
    for i in range(len(ds)):
        f = ds[i]
        reported += mapper.add_frame(f["color"], f["depth"], f["world_from_camera"], name=f["name"])
    reported += mapper.finish()
    assert len(reported) == 3 and not any(r["failed"] for r in reported)
    for r in reported:
        assert len(r["frames"]) == 10
        assert len(r["frames_sent"]) == 3 and set(r["frames_sent"]) <= set(r["frames"]), r["frames_sent"]
        assert r["mapping"]["objects_lifted"] > 0
    assert len(mapper.graph().objects) > 0
    with pytest.raises(zing3d.ArgumentError):
        zing3d.Mapper(ds.intrinsics, vlm="sim", sim_dataset=s.path, frames_per_call=0)
