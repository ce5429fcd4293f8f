#!/usr/bin/env bash
# A short fuzzing run of every target, for CI: fuzz/smoke.sh [seconds per target] [runs]
#
# Builds the targets, then runs each one on its seed corpus for at most 15 s or 20000
# executions (whichever comes first), with a fixed seed and a throw-away corpus directory, so that
# nothing in the tree changes but fuzz/target/ and, on a failure, fuzz/artifacts/<target>/.
# Exits non-zero on any crash, OOM or timeout; the last line reads "fuzz: N passed, N failed".
set -euo pipefail

here="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
seconds="${1:-15}"
runs="${2:-20000}"
work="$(mktemp -d "${TMPDIR:-/tmp}/zing3d-fuzz-smoke.XXXXXX")"
trap 'rm -rf "$work"' EXIT

FUZZ_WORK="$work" FUZZ_MAX_TIME="$seconds" FUZZ_SEED="${FUZZ_SEED:-1}" FUZZ_NICE="${FUZZ_NICE:-0}" \
    "$here/run.sh" all "$runs"
