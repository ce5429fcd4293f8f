# Sourced by run.sh and smoke.sh: the build of the fuzz targets on stable Rust.
#
# The targets are libFuzzer binaries (crate libfuzzer-sys, which compiles libFuzzer's C++ with the
# system C++ compiler). Coverage instrumentation comes from LLVM's SanitizerCoverage pass, which
# stable rustc runs with `-C passes=sancov-module` and the `-sanitizer-coverage-*` LLVM options;
# no `-Z` flag (nightly) is needed. There is no AddressSanitizer (that needs `-Z sanitizer`):
# what is found is what Rust itself checks (panics, overflow checks, debug assertions, allocation
# failures), plus the RSS and time limits of libFuzzer.
#
# `--target` is passed explicitly so that RUSTFLAGS reach only the fuzzed code, not build
# scripts and proc macros (which would fail to link against the coverage callbacks).

FUZZ_DIR="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
FUZZ_TRIPLE="${FUZZ_TRIPLE:-$(rustc -vV | sed -n 's/^host: //p')}"
# FUZZ_TARGET_DIR moves the build elsewhere (CI keeps it between clean clones).
export CARGO_TARGET_DIR="${FUZZ_TARGET_DIR:-$FUZZ_DIR/target}"
FUZZ_RUSTFLAGS="-C passes=sancov-module \
 -C llvm-args=-sanitizer-coverage-level=4 \
 -C llvm-args=-sanitizer-coverage-inline-8bit-counters \
 -C llvm-args=-sanitizer-coverage-pc-table \
 -C llvm-args=-sanitizer-coverage-trace-compares \
 --cfg fuzzing \
 -C debug-assertions -C overflow-checks \
 -C opt-level=3 -C debuginfo=line-tables-only"
FUZZ_BIN_DIR="$CARGO_TARGET_DIR/$FUZZ_TRIPLE/release"

# All targets, in the order run.sh runs them.
FUZZ_ALL_TARGETS="vlm_answer prune_answer graph_json ply npy depth_image color_image trajectory checkpoint rosbag ros_message"

# Builds the given targets (binary names); extra cargo arguments in FUZZ_CARGO_ARGS.
fuzz_build() {
    local bins=()
    for t in "$@"; do bins+=(--bin "$t"); done
    # shellcheck disable=SC2086
    (cd "$FUZZ_DIR" && RUSTFLAGS="$FUZZ_RUSTFLAGS" cargo build --release \
        --target "$FUZZ_TRIPLE" ${FUZZ_CARGO_ARGS:-} "${bins[@]}")
}

# -max_len and dictionary of each target.
fuzz_max_len() {
    case "$1" in
        vlm_answer) echo 65536 ;;
        prune_answer) echo 16384 ;;
        graph_json) echo 32768 ;;
        ply) echo 8192 ;;
        npy) echo 4096 ;;
        depth_image | color_image) echo 16384 ;;
        trajectory) echo 8192 ;;
        checkpoint) echo 65536 ;;
        *) echo 4096 ;;
    esac
}
fuzz_dict() {
    case "$1" in
        vlm_answer | prune_answer) echo "$FUZZ_DIR/dict/json.dict" ;;
        graph_json) echo "$FUZZ_DIR/dict/graph_json.dict" ;;
        checkpoint) echo "$FUZZ_DIR/dict/checkpoint.dict" ;;
        ply) echo "$FUZZ_DIR/dict/ply.dict" ;;
        npy) echo "$FUZZ_DIR/dict/npy.dict" ;;
        depth_image | color_image) echo "$FUZZ_DIR/dict/image.dict" ;;
        trajectory) echo "$FUZZ_DIR/dict/trajectory.dict" ;;
    esac
}
