#!/usr/bin/env bash
# Regenerates the seed corpora in fuzz/corpus/ (see seedgen/src/main.rs). An ordinary build,
# not instrumented; it shares fuzz/target/ with the fuzz targets' host build.
set -euo pipefail
here="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
(cd "$here/seedgen" && CARGO_TARGET_DIR="$here/target" RUSTFLAGS="" cargo run --release --quiet -- "$here/corpus")
