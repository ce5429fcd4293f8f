"""Shared fixtures of the Python package's tests: the sample data beside the checkout, the CLI binary,
and one small synthetic scene built once per session."""

from __future__ import annotations

import os
import pathlib
import shutil
import subprocess

import pytest

ROOT = pathlib.Path(__file__).resolve().parents[3]
DATA = ROOT.parent / "shared" / "data"
ICL = DATA / "icl_livingroom1"
ICL_ANSWERS = ICL / "reference_2dsg"


def data_dir() -> pathlib.Path:
    """The sample data; the tests fail (never skip) when it is missing."""
    if not (DATA / "README.md").is_file():
        raise AssertionError(f"the sample data is missing: expected {DATA} beside the checkout")
    return DATA


def zing3d_cli() -> list:
    """The command line of the `zing3d` binary: $ZING3D_BIN, else `cargo run` in the checkout."""
    binary = os.environ.get("ZING3D_BIN")
    if binary:
        return [binary]
    cargo = shutil.which("cargo")
    assert cargo, "set ZING3D_BIN to the zing3d binary, or put cargo on PATH"
    return [cargo, "run", "--quiet", "-p", "zing3d-cli", "--"]


def run_cli(*args: str, cwd: pathlib.Path = ROOT) -> subprocess.CompletedProcess:
    out = subprocess.run([*zing3d_cli(), *args], cwd=cwd, capture_output=True, text=True, timeout=900)
    assert out.returncode == 0, f"zing3d {' '.join(args)} failed ({out.returncode}):\n{out.stderr}"
    return out


@pytest.fixture(scope="session")
def scene(tmp_path_factory):
    """A 2-room synthetic scene of 40 frames, and its graph built with the simulated VLM."""
    import zing3d

    root = tmp_path_factory.mktemp("scene")
    s = zing3d.synth(root / "dataset", seed=1, rooms=2, frames=40, progress=False)
    graph = zing3d.build(s.path, vlm="sim", out=root / "build", progress=False)
    return s, graph
