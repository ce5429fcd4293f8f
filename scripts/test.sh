#!/usr/bin/env bash
# The tests, on any machine: installs what the tests need and is missing (Debian's chromium for the
# page tests, networkx for the export cross-check, requests for the example client), then runs the
# whole workspace's tests, then builds the Python package into a virtual environment and runs its
# pytest suite and the ROS 2 bag tests (crates/zing3d-ros/tests/bags). README.md's test command;
# .ci/run runs it too. Extra arguments go to `cargo test` (e.g. `scripts/test.sh -p zing3d-mapping`).
set -euo pipefail
cd "$(dirname "$0")/.."

if [ ! -f ../shared/data/README.md ]; then
  echo "error: the sample data is missing: expected ../shared/data beside the checkout ($(pwd)/../shared/data)" >&2
  exit 1
fi
command -v cargo >/dev/null || { echo "error: cargo is not installed" >&2; exit 1; }

# The viewer's browser tests (crates/zing3d-viewer/tests/it/browser.rs) need headless Chromium; they fail
# without it unless ZING3D_SKIP_BROWSER_TESTS=1. Install Debian's package when it is missing.
if [ "${ZING3D_SKIP_BROWSER_TESTS:-}" = 1 ]; then
  echo "ZING3D_SKIP_BROWSER_TESTS=1: not installing chromium; the viewer's browser tests will be skipped"
elif ! command -v chromium >/dev/null; then
  SUDO=()
  if [ "$(id -u)" != 0 ] && command -v sudo >/dev/null; then
    SUDO=(sudo)
  fi
  if [ "$(id -u)" = 0 ] || [ "${#SUDO[@]}" -gt 0 ]; then
    echo "chromium not found: installing Debian's chromium (${SUDO[*]:-as root}: apt-get update; apt-get install -y --no-install-recommends chromium)"
    "${SUDO[@]}" env DEBIAN_FRONTEND=noninteractive apt-get update
    "${SUDO[@]}" env DEBIAN_FRONTEND=noninteractive apt-get install -y --no-install-recommends chromium
    echo "installed: $(chromium --version 2>/dev/null || echo 'chromium, version unknown')"
  else
    echo "warning: chromium is missing and this is neither root nor has sudo: the viewer's browser tests will fail" >&2
    echo "         (install Debian's chromium, or set ZING3D_SKIP_BROWSER_TESTS=1)" >&2
  fi
fi

# The GraphML/node-link exports are cross-checked with networkx (crates/zing3d-graph/src/export/tests.rs); that
# test fails without it.
if ! python3 -c "import networkx" 2>/dev/null; then
  echo "networkx not found: installing it for python3 ($(command -v python3))"
  python3 -m pip install --quiet networkx 2>/dev/null \
    || python3 -m pip install --quiet --break-system-packages networkx
fi

# The serve example client (examples/stream_dataset.py) is run by the CLI tests; it needs requests.
if ! python3 -c "import requests" 2>/dev/null; then
  echo "requests not found: installing it for python3 ($(command -v python3))"
  python3 -m pip install --quiet requests 2>/dev/null \
    || python3 -m pip install --quiet --break-system-packages requests
fi

if [ "$#" -eq 0 ]; then
  set -- --workspace
  python_tests=1
fi
cargo test --locked "$@"

# The Python package (crates/zing3d-python): installed with pip into its own virtual environment (a dev
# build, which reuses the workspace's compiled crates; users' `pip install ./crates/zing3d-python` builds
# release), then its pytest suite, which compares with the CLI binary the cargo tests just built, and the
# ROS 2 bag tests, which write rosbag2 MCAP files from the sample data with mcap-ros2-support and read
# them with the package and the CLI. Only on a whole run (no arguments).
if [ "${python_tests:-0}" = 1 ]; then
  target="${CARGO_TARGET_DIR:-$PWD/target}"
  venv="${ZING3D_PYTHON_VENV:-$target/python-venv}"
  if [ ! -x "$venv/bin/python" ]; then
    echo "creating the Python test environment in $venv"
    python3 -m venv "$venv" || {
      echo "error: python3 -m venv failed: install Python's venv module (Debian: apt-get install python3-venv)" >&2
      exit 1
    }
  fi
  "$venv/bin/python" -m pip install --quiet --disable-pip-version-check "maturin>=1.9,<2" numpy pytest pillow matplotlib networkx tqdm \
    mcap mcap-ros2-support zstandard lz4
  echo "building and installing the zing3d Python package into $venv"
  MATURIN_PEP517_ARGS="--profile dev" CARGO_TARGET_DIR="$target" \
    "$venv/bin/python" -m pip install --quiet --disable-pip-version-check --force-reinstall --no-deps ./crates/zing3d-python
  ZING3D_BIN="$target/debug/zing3d" MPLBACKEND=Agg "$venv/bin/python" -m pytest -q crates/zing3d-python/tests crates/zing3d-ros/tests/bags
fi
