"""zing3d.build gives the CLI's graph; load/save/export round trips; evaluation as `zing3d eval`."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

import zing3d

from conftest import ICL, ICL_ANSWERS, data_dir, run_cli


def test_the_icl_living_room_built_from_python_is_the_graph_the_cli_builds(tmp_path):
    data_dir()
    cli_out = tmp_path / "cli"
    run_cli("build", str(ICL), "--stride", "5", "--vlm", f"replay:{ICL_ANSWERS}", "--out", str(cli_out))
    graph = zing3d.build(ICL, vlm=f"replay:{ICL_ANSWERS}", stride=5, out=tmp_path / "py", progress=False)
    cli = json.loads((cli_out / "graph.json").read_text())
    ours = json.loads((tmp_path / "py" / "graph.json").read_text())
    assert ours == cli
    assert json.loads(graph.to_json(clouds=True)) == cli
    assert [o.label for o in graph.objects] == [o["label"] for o in cli["objects"]]
    assert len(graph.objects) == 5 and len(graph.rooms) == 1
    assert graph.summary["chunks_done"] == graph.summary["chunks"] == 5
    for f in ("graph.json", "run_report.json", "index.html", "map.yaml"):
        assert (tmp_path / "py" / f).is_file(), f
    assert graph.has_map


def test_objects_carry_numpy_geometry_and_clouds(scene):
    _, graph = scene
    assert len(graph.objects) >= 15
    for o in graph.objects:
        assert o.centroid.shape == (3,) and o.centroid.dtype == np.float64
        assert o.bbox.shape == (2, 3) and np.all(o.bbox[0] <= o.bbox[1])
        assert 0.0 <= o.confidence <= 1.0
        points = graph.points(o.id)
        assert points.dtype == np.float32 and points.ndim == 2 and points.shape[1] == 3
        assert points.flags["C_CONTIGUOUS"] and len(points) > 0
        # The cloud lies in the box (up to a voxel).
        assert np.all(points >= o.bbox[0] - 0.03) and np.all(points <= o.bbox[1] + 0.03)
        colors = graph.colors(o.id)
        assert colors is not None and colors.shape == points.shape and colors.dtype == np.uint8
        if o.room_id is not None:
            assert o.room == next(r.name for r in graph.rooms if r.id == o.room_id)
    with pytest.raises(KeyError):
        graph.points(10_000)


def test_save_and_load_round_trip_and_exports(scene, tmp_path):
    _, graph = scene
    path = tmp_path / "g.json"
    graph.save(path)
    back = zing3d.load(path)
    assert json.loads(back.to_json()) == json.loads(graph.to_json())
    assert np.array_equal(back.points(graph.objects[0].id), graph.points(graph.objects[0].id))
    for fmt, name in [("graphml", "g.graphml"), ("node-link", "g.nl.json"), ("dot", "g.dot"), ("ply", "g.ply"), ("html", "g.html"), ("json", "g2.json")]:
        graph.export(fmt, tmp_path / name)
        assert (tmp_path / name).stat().st_size > 100, fmt
    assert (tmp_path / "g.html").read_text().lstrip().lower().startswith("<!doctype html")
    assert json.loads((tmp_path / "g2.json").read_text())["format"] == "zing3d-scene-graph"
    with pytest.raises(zing3d.ArgumentError, match="unknown export format"):
        graph.export("xlsx", tmp_path / "g.xlsx")


def test_to_networkx_holds_every_node_and_relation(scene):
    nx = pytest.importorskip("networkx")
    _, graph = scene
    g = graph.to_networkx()
    assert isinstance(g, nx.DiGraph)
    objects = {n for n, d in g.nodes(data=True) if d["layer"] == "object"}
    assert objects == {f"object:{o.id}" for o in graph.objects}
    assert {n for n, d in g.nodes(data=True) if d["layer"] == "room"} == {f"room:{r.id}" for r in graph.rooms}
    for o in graph.objects:
        d = g.nodes[f"object:{o.id}"]
        assert d["label"] == o.label
        assert np.allclose(d["centroid"], o.centroid)
        if o.room_id is not None:
            assert g.edges[f"room:{o.room_id}", f"object:{o.id}"]["kind"] == "contains"
    relation_links = [(a, b) for a, b, d in g.edges(data=True) if d["kind"] == "relation"]
    assert sorted(relation_links) == sorted((f"object:{r.source}", f"object:{r.target}") for r in graph.relations)
    # networkx's own writer and reader agree with it.
    h = nx.node_link_graph(nx.node_link_data(g, edges="links"), edges="links")
    assert set(h.nodes) == set(g.nodes) and set(h.edges) == set(g.edges)


def test_evaluate_gives_the_keys_of_zing3d_eval_json(scene):
    s, graph = scene
    ours = zing3d.evaluate(graph, truth=s.truth)
    cli = json.loads(run_cli("eval", str(graph.out_dir) + "/graph.json", "--truth", s.truth, "--json").stdout)
    assert set(ours) == set(cli)
    for k in ("node_precision", "recall", "duplicates", "edge_precision", "room_precision", "object_count_ratio"):
        assert ours[k] == cli[k], k
    assert 0.8 <= ours["node_precision"] <= 1.0 and ours["sim_chunk_precision"] is not None
    with pytest.raises(zing3d.ArgumentError):
        zing3d.evaluate(graph)


def test_bad_inputs_raise_zing3d_errors(tmp_path):
    with pytest.raises(zing3d.DatasetError) as e:
        zing3d.build(tmp_path / "nothing-here", vlm=f"replay:{ICL_ANSWERS}", out=tmp_path / "o", progress=False)
    assert isinstance(e.value, zing3d.Error) and "nothing-here" in str(e.value)
    with pytest.raises(zing3d.VlmError, match="sim"):
        zing3d.build(ICL, vlm="sim", out=tmp_path / "o", progress=False)
    not_a_graph = tmp_path / "bad.json"
    not_a_graph.write_text('{"format": "something else"}')
    with pytest.raises(zing3d.GraphError, match="not a zing3d graph"):
        zing3d.load(not_a_graph)
    with pytest.raises(zing3d.DatasetError):
        zing3d.Dataset(tmp_path)
    with pytest.raises(zing3d.ArgumentError, match="unknown grounding"):
        zing3d.build(ICL, vlm=f"replay:{ICL_ANSWERS}", grounding="magic", out=tmp_path / "g", progress=False)
    with pytest.raises(TypeError, match="unexpected keyword"):
        zing3d.build(ICL, vlm="sim", temperature=0.3)
    with pytest.raises(zing3d.ArgumentError, match="rooms"):
        zing3d.synth(tmp_path / "s", rooms=1, progress=False)
    with pytest.raises(zing3d.ArgumentError, match="door widths"):
        zing3d.synth(tmp_path / "s", door_widths=(1.0, 0.8), progress=False)
    with pytest.raises(zing3d.ArgumentError, match="storeys"):
        zing3d.synth(tmp_path / "s", floors=3, progress=False)


def test_a_frame_budget_and_a_smaller_side_cut_the_tokens_the_run_report_counts(tmp_path):
    """`frames_per_call` and `max_image_side` reach the requests as `zing3d build`'s flags do."""
    s = zing3d.synth(tmp_path / "s", seed=2, rooms=2, frames=20, width=160, height=120, progress=False)
    full = zing3d.build(s.path, vlm="sim", out=tmp_path / "full", progress=False, viewer=False)
    cut = zing3d.build(s.path, vlm="sim", out=tmp_path / "cut", progress=False, viewer=False,
                       frames_per_call=3, max_image_side=128)
    reports = [json.loads((Path(g.out_dir) / "run_report.json").read_text()) for g in (full, cut)]
    full_totals, cut_totals = (r["vlm"]["totals"] for r in reports)
    assert full_totals["images"] == 20 and cut_totals["images"] <= 6
    assert cut_totals["input_image_tokens"] < full_totals["input_image_tokens"] / 3
    assert all(len(c["frames_sent"]) <= 3 for c in reports[1]["chunks"])
    assert "frames_sent" not in reports[0]["chunks"][0]
    assert full_totals["tokens_estimated"] is True
    with pytest.raises(zing3d.ArgumentError, match="frames per call"):
        zing3d.build(s.path, vlm="sim", out=tmp_path / "bad", progress=False, frames_per_call=0)
    with pytest.raises(zing3d.ArgumentError, match="max_image_side"):
        zing3d.build(s.path, vlm="sim", out=tmp_path / "bad", progress=False, max_image_side="huge")


def test_synth_makes_two_storeys_varied_doors_and_an_open_plan(tmp_path):
    """The house options of `zing3d synth` reach the truth: two storeys with a stair, doors drawn from
    the range, one open-plan opening per storey."""
    s = zing3d.synth(tmp_path / "s", seed=2, rooms=3, floors=2, frames=4, width=64, height=48,
                     door_widths=(0.8, 1.0), open_plan=True, progress=False)
    truth = json.loads((Path(s.path) / "truth.json").read_text())
    assert [f["index"] for f in truth["floors"]] == [0, 1]
    assert len(truth["stairs"]) == 1
    opened = [d for d in truth["doorways"] if d.get("open")]
    assert len(opened) == 2, truth["doorways"]
    assert all(0.8 <= d["width_m"] <= 1.0 for d in truth["doorways"] if not d.get("open"))
    assert s.frames == 4


def test_an_exception_in_the_progress_callback_stops_the_build_and_resume_finishes_it(tmp_path):
    """Ctrl-C (or any error) seen after a chunk stops sending chunks; the chunks done are written, and
    `resume=True` goes on to the graph of a whole build."""
    data_dir()
    full = zing3d.build(ICL, vlm=f"replay:{ICL_ANSWERS}", stride=5, out=tmp_path / "full", progress=False)

    def interrupt(kind, a, b, failed):
        if kind == "chunk":
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        zing3d._native.build(str(ICL), str(tmp_path / "cut"), vlm=f"replay:{ICL_ANSWERS}", stride=5, concurrency=1, progress=interrupt)
    report = json.loads((tmp_path / "cut" / "run_report.json").read_text())
    assert 1 <= len([c for c in report["chunks"] if c.get("mapping")]) < 5
    resumed = zing3d.build(ICL, vlm=f"replay:{ICL_ANSWERS}", stride=5, out=tmp_path / "cut", resume=True, progress=False, concurrency=1)
    assert json.loads(resumed.to_json(clouds=True)) == json.loads(full.to_json(clouds=True))


def test_rooms_from_the_map_carry_outlines_and_doorways(scene):
    _, graph = scene
    regions = [r for r in graph.rooms if r.polygon is not None]
    assert regions, "the synthetic scene's floor gives rooms from the map"
    for r in regions:
        assert r.polygon.ndim == 2 and r.polygon.shape[1] == 3 and len(r.polygon) >= 3
        assert r.area_m2 is not None and r.area_m2 > 1.0
        # At floor height: every outline point at one height along up.
        heights = r.polygon @ graph.world_up
        assert np.ptp(heights) < 1e-6
    ids = {r.id for r in graph.rooms}
    for d in graph.doorways:
        assert set(d.rooms) <= ids and d.rooms[0] < d.rooms[1]
        assert d.position.shape == (3,) and 0.3 < d.width_m < 1.5
    # One storey: its floor at the outlines' height, every room from the map on it, no stairs.
    assert [f.index for f in graph.floors] == [0] and graph.stairs == []
    floor = graph.floors[0]
    assert abs(float(regions[0].polygon[0] @ graph.world_up) - floor.height_m) < 0.05
    assert all(r.floor == 0 for r in regions) and sorted(floor.rooms) == sorted(r.id for r in regions)
