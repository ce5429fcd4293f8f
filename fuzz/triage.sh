#!/usr/bin/env bash
# Groups the artifacts of fuzz targets by where they fail: fuzz/triage.sh [--minimize] [target...]
#
# Each artifact in fuzz/artifacts/<target>/ is run once (RUST_BACKTRACE=1); its signature is the
# first frame in the project's crates/ (or in the target) plus the panic location (or the allocation-limit report).
# Prints one block per distinct signature: how many artifacts, the smallest one, its panic
# message and the project frames of its stack. With --minimize, the smallest input of each
# signature is also minimised by libFuzzer into fuzz/artifacts/<target>/minimized-<signature hash>.
# Needs the targets built (run.sh or smoke.sh builds them).
set -euo pipefail

source "$(dirname "${BASH_SOURCE[0]}")/env.sh"

minimize=""
if [ "${1:-}" = --minimize ]; then
    minimize=1
    shift
fi
if [ "$#" -eq 0 ]; then
    # shellcheck disable=SC2086
    set -- $FUZZ_ALL_TARGETS
fi

crates="$(cd "$FUZZ_DIR/.." && pwd)/crates/"
for t in "$@"; do
    dir="$FUZZ_DIR/artifacts/$t"
    bin="$FUZZ_BIN_DIR/$t"
    [ -d "$dir" ] || continue
    mapfile -t files < <(find "$dir" -maxdepth 1 -type f \( -name 'crash-*' -o -name 'oom-*' -o -name 'timeout-*' -o -name 'minimized-*' \) | sort)
    [ "${#files[@]}" -gt 0 ] || continue
    declare -A count=() smallest=() size=() report=()
    for f in "${files[@]}"; do
        out="$(RUST_BACKTRACE=1 timeout 60 "$bin" -rss_limit_mb=512 -timeout=10 -runs=1 "$f" 2>&1 | tr -d '\0' || true)"
        where="$(grep -m1 -oE 'panicked at [^ ]+:[0-9]+:[0-9]+' <<<"$out" || true)"
        if grep -q '==zing3d-fuzz== out-of-memory' <<<"$out"; then where="allocation over the limit"; fi
        if grep -q 'ERROR: libFuzzer: timeout' <<<"$out"; then where="timeout"; fi
        if grep -q 'ERROR: libFuzzer: out-of-memory' <<<"$out"; then where="rss over the limit"; fi
        frames="$(grep -oE "at (${crates}|\./fuzz_targets/)[^ ]+:[0-9]+" <<<"$out" \
            | sed -E "s#at (${crates}|\./)##" | head -6 || true)"
        top="$(head -1 <<<"$frames")"
        if [ -z "$where" ] && [ -z "$top" ]; then where="no longer fails"; fi
        sig="${top:-?} / ${where:-?}"
        count[$sig]=$((${count[$sig]:-0} + 1))
        bytes="$(stat -c %s "$f")"
        if [ -z "${size[$sig]:-}" ] || [ "$bytes" -lt "${size[$sig]}" ]; then
            size[$sig]=$bytes
            smallest[$sig]=$f
            msg="$(grep -A1 -m1 'panicked at' <<<"$out" | tail -1 | cut -c1-300 || true)"
            oom="$(grep -m1 '==zing3d-fuzz==' <<<"$out" || true)"
            report[$sig]="$(printf '   message: %s\n   frames:\n%s' "${msg:-$oom}" "$(sed 's/^/     /' <<<"$frames")")"
        fi
    done
    echo "== $t: ${#files[@]} artifacts, ${#count[@]} distinct"
    for sig in "${!count[@]}"; do
        echo "-- $sig"
        echo "   artifacts: ${count[$sig]}; smallest: ${smallest[$sig]} (${size[$sig]} bytes)"
        echo "${report[$sig]}"
        if [ -n "$minimize" ] && [ "$sig" != "? / no longer fails" ]; then
            hash="$(sha1sum <<<"$sig" | cut -c1-12)"
            min="$dir/minimized-$hash"
            "$bin" -minimize_crash=1 -runs=20000 -max_total_time=60 -rss_limit_mb=512 -timeout=10 \
                -exact_artifact_path="$min" "${smallest[$sig]}" >/dev/null 2>&1 || true
            if [ -s "$min" ]; then
                echo "   minimised: $min ($(stat -c %s "$min") bytes)"
            fi
        fi
    done
    unset count smallest size report
done
