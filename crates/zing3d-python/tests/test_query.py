"""Queries from Python: the answer of `zing3d query --json`, as typed values."""

from __future__ import annotations

import json

import numpy as np
import pytest

import zing3d

from conftest import run_cli


def test_a_query_gives_goal_target_path_and_kept_objects(scene):
    _, graph = scene
    pose = [1.0, 1.0, 1.2]
    answer = graph.query("go near the sofa", pose=pose, max=3)
    assert graph.object(answer.goal_id).label in {"couch", "sofa"} or "sofa" in answer.goal["label"] or "couch" in answer.goal["label"]
    assert answer.target is not None and answer.path.shape[1] == 3 and len(answer.path) >= 2
    assert np.linalg.norm(answer.path[0][:2] - np.array(pose[:2])) < 0.5
    assert np.linalg.norm(answer.path[-1][:2] - np.array(answer.target["position"][:2])) < 0.2
    assert len(answer.kept) <= 3 and answer.goal_id not in answer.kept_ids
    assert answer.path_length_m is not None and answer.path_length_m > 0
    cli = json.loads(
        run_cli("query", f"{graph.out_dir}/graph.json", "go near the sofa", "--pose", "1,1,1.2", "--max", "3", "--json").stdout
    )
    assert cli["goal"]["id"] == answer.goal_id and [k["id"] for k in cli["kept"]] == answer.kept_ids
    assert np.allclose(np.asarray(cli["path"]), answer.path)
    assert "goal:" in str(answer)


def test_a_query_without_a_pose_still_names_a_goal(scene):
    _, graph = scene
    answer = graph.query("somewhere to sit")
    assert answer.goal_id in {o.id for o in graph.objects}
    assert len(answer.path) == 0 and answer.path_length_m is None


def test_bad_query_arguments_are_refused(scene):
    _, graph = scene
    with pytest.raises(zing3d.ArgumentError):
        graph.query("go near the sofa", pose=[1.0, 2.0])
    with pytest.raises(zing3d.ArgumentError):
        graph.query("go near the sofa", pose=[1e308, 0.0, 0.0])
    with pytest.raises(zing3d.ArgumentError):
        graph.query("go near the sofa", robot_radius=-1.0)
    with pytest.raises(zing3d.QueryError, match="sim_dataset"):
        graph.query("go near the sofa", vlm="sim")


def test_a_room_is_a_goal_and_an_unmet_room_constraint_is_warned(scene):
    _, graph = scene
    room = graph.rooms[0]
    answer = graph.query(f"go to the {room.room_type}", pose=[1.0, 1.0, 1.2])
    assert answer.goal_kind == "room"
    assert answer.goal_id in {r.id for r in graph.rooms}
    assert "goal: room" in str(answer)
    # An object asked for in a room of another type that holds none of its kind.
    labels = [o.label for o in graph.objects]
    types = {r.id: r.room_type for r in graph.rooms}
    for o in graph.objects:
        others = [
            r
            for r in graph.rooms
            if r.room_type != types.get(o.room_id) and all(graph.object(m).label != o.label for m in r.objects)
        ]
        if labels.count(o.label) == 1 and others:
            answer = graph.query(f"the {o.label} in the {others[0].room_type}")
            assert answer.warnings, answer
            assert any(not c["met"] for c in answer.constraints), answer.constraints
            break
    else:
        raise AssertionError("the 2-room scene has an object with a unique label and a room of another type")
