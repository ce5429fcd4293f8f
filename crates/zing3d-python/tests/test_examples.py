"""The examples in examples/python run as a user would run them."""

from __future__ import annotations

import os
import subprocess
import sys

from conftest import ROOT


def test_the_quickstart_builds_queries_and_draws_its_figure(tmp_path):
    env = dict(os.environ, MPLBACKEND="Agg")
    out = subprocess.run(
        [sys.executable, str(ROOT / "examples" / "python" / "quickstart.py"), "--out", str(tmp_path)],
        capture_output=True, text=True, timeout=600, env=env, cwd=tmp_path,
    )
    assert out.returncode == 0, out.stderr
    assert "<zing3d.SceneGraph:" in out.stdout and "node precision" in out.stdout
    assert "goal: #" in out.stdout and "path:" in out.stdout
    figure = tmp_path / "quickstart.png"
    assert figure.is_file() and figure.stat().st_size > 20_000
    assert (tmp_path / "build" / "graph.json").is_file() and (tmp_path / "build" / "index.html").is_file()
    # The goal of "go near the sofa" is the sofa.
    goal = next(line for line in out.stdout.splitlines() if line.startswith("goal: #"))
    assert "sofa" in goal or "couch" in goal, goal
