#!/usr/bin/env bash
# Builds and runs fuzz targets: fuzz/run.sh <target|all> [runs]
#
#   runs      libFuzzer -runs (default 10000000)
#
# Environment:
#   FUZZ_MAX_TIME=S    also stop each target after S seconds (-max_total_time)
#   FUZZ_KEEP_GOING=1  do not stop at the first crash: fork mode with -ignore_crashes,
#                      -ignore_ooms and -ignore_timeouts, for campaigns that collect several
#   FUZZ_NICE=N        niceness of the fuzzer (default 10); FUZZ_SEED=N fixes -seed
#   FUZZ_WORK=DIR      where the corpus grows (default fuzz/work); FUZZ_NO_BUILD=1 skips the build
#   FUZZ_ARGS="..."    more libFuzzer flags
#
# Seeds are read from fuzz/corpus/<target>/ (committed) and fuzz/work/<target>/ (grown, not
# committed); new inputs go to the latter. Crashes, OOMs and timeouts go to
# fuzz/artifacts/<target>/, the log to fuzz/work/<target>.log. Prints a line per target:
# executions, exec/s, peak RSS, new crashes / OOMs / timeouts. Exits non-zero if a target
# found any, or failed to run.
set -euo pipefail

source "$(dirname "${BASH_SOURCE[0]}")/env.sh"

what="${1:-}"
runs="${2:-10000000}"
if [ -z "$what" ]; then
    echo "usage: $0 <target|all> [runs]   (targets: $FUZZ_ALL_TARGETS)" >&2
    exit 2
fi
if [ "$what" = all ]; then
    read -r -a targets <<<"$FUZZ_ALL_TARGETS"
else
    targets=("$what")
    case " $FUZZ_ALL_TARGETS " in
        *" $what "*) ;;
        *) echo "unknown target $what (targets: $FUZZ_ALL_TARGETS)" >&2; exit 2 ;;
    esac
fi

if [ -z "${FUZZ_NO_BUILD:-}" ]; then
    fuzz_build "${targets[@]}"
fi

work="${FUZZ_WORK:-$FUZZ_DIR/work}"
# Absolute: the fuzzer runs from inside it, and a relative FUZZ_WORK would name a folder below itself.
mkdir -p "$work"
work="$(cd "$work" && pwd)"
summary=()
status=0
passed=0
failed=0
for t in "${targets[@]}"; do
    bin="$FUZZ_BIN_DIR/$t"
    corpus="$FUZZ_DIR/corpus/$t"
    grown="$work/$t"
    artifacts="$FUZZ_DIR/artifacts/$t"
    log="$work/$t.log"
    mkdir -p "$grown" "$artifacts" "$corpus"
    before="$(ls -1 "$artifacts" | sort)"

    args=(
        "-runs=$runs"
        -rss_limit_mb=512
        -malloc_limit_mb=512
        -timeout=10
        "-max_len=$(fuzz_max_len "$t")"
        "-artifact_prefix=$artifacts/"
        -print_final_stats=1
    )
    dict="$(fuzz_dict "$t")"
    if [ -n "$dict" ]; then args+=("-dict=$dict"); fi
    if [ -n "${FUZZ_MAX_TIME:-}" ]; then args+=("-max_total_time=$FUZZ_MAX_TIME"); fi
    if [ -n "${FUZZ_SEED:-}" ]; then args+=("-seed=$FUZZ_SEED"); fi
    if [ -n "${FUZZ_KEEP_GOING:-}" ]; then
        args+=(-fork=1 -ignore_crashes=1 -ignore_ooms=1 -ignore_timeouts=1)
    fi
    # shellcheck disable=SC2206
    if [ -n "${FUZZ_ARGS:-}" ]; then args+=($FUZZ_ARGS); fi

    echo "== $t: $bin ${args[*]} $grown $corpus" >&2
    rc=0
    start="$(date +%s.%N)"
    # GNU time, where there is one, gives the peak RSS of the whole process tree (fork mode's
    # children print none of their own to the log).
    timer=()
    if [ -x /usr/bin/time ]; then timer=(/usr/bin/time -f '%M' -o "$work/$t.maxrss_kb"); fi
    (cd "$work" && nice -n "${FUZZ_NICE:-10}" "${timer[@]}" "$bin" "${args[@]}" "$grown" "$corpus") \
        >"$log" 2>&1 || rc=$?

    # Figures from libFuzzer's log: final stats when it prints them, else its last status line.
    execs="$(sed -n 's/^stat::number_of_executed_units: *//p' "$log" | tail -1)"
    speed="$(sed -n 's/^stat::average_exec_per_sec: *//p' "$log" | tail -1)"
    rss="$(sed -n 's/^stat::peak_rss_mb: *//p' "$log" | tail -1)"
    last="$(grep -E '^#[0-9]+' "$log" | tail -1 || true)"
    if [ -z "$execs" ]; then execs="$(sed -E -n 's/^#([0-9]+).*/\1/p' <<<"$last")"; fi
    if [ -z "$speed" ]; then
        # Fork mode: the status line's exec/s is the last job's; average over the whole run.
        secs="$(sed -E -n 's/.* time: ([0-9]+)s.*/\1/p' <<<"$last")"
        if [ -n "$execs" ] && [ "${secs:-0}" -gt 0 ]; then speed=$((execs / secs)); fi
    fi
    if [ "${speed:-0}" = 0 ] && [ -n "$execs" ]; then
        # Runs shorter than a second: libFuzzer rounds to 0; use the wall time (start-up included).
        speed="$(awk -v n="$execs" -v a="$start" -v b="$(date +%s.%N)" 'BEGIN { printf "%d", n / (b - a) }')"
    fi
    if [ -z "$rss" ] && [ -s "$work/$t.maxrss_kb" ]; then
        rss="$(awk '/^[0-9]+$/ { printf "%d", $1 / 1024 }' "$work/$t.maxrss_kb")"
    fi
    if [ -z "$rss" ]; then
        rss="$(grep -Eo 'rss: [0-9]+Mb' "$log" | sed -E 's/rss: ([0-9]+)Mb/\1/' | sort -n | tail -1 || true)"
    fi
    after="$(ls -1 "$artifacts" | sort)"
    new="$(comm -13 <(echo "$before") <(echo "$after") | grep -E '^(crash|oom|timeout|leak)-' || true)"
    crashes="$(grep -c '^crash-' <<<"$new" || true)"
    ooms="$(grep -c '^oom-' <<<"$new" || true)"
    timeouts="$(grep -c '^timeout-' <<<"$new" || true)"
    line="$(printf '%-13s execs=%-10s exec/s=%-7s peak_rss_mb=%-5s crashes=%s ooms=%s timeouts=%s rc=%s' \
        "$t" "${execs:-?}" "${speed:-?}" "${rss:-?}" "$crashes" "$ooms" "$timeouts" "$rc")"
    echo "$line"
    summary+=("$line")
    for f in $new; do echo "   new artifact: $artifacts/$f"; done
    if [ "$rc" -ne 0 ] || [ -n "$new" ]; then
        status=1
        failed=$((failed + 1))
        echo "   log: $log" >&2
        # The first failure's message and the top of its stack (the log may be in a temporary folder).
        awk '/panicked at|==zing3d-fuzz==|ERROR: libFuzzer/ { on = 1 } on && n < 40 { print "   | " $0; n++ }' \
            "$log" >&2 || true
        grep -E "Test unit written|artifact_prefix.*crash" "$log" | head -3 >&2 || true
    else
        passed=$((passed + 1))
    fi
done

echo "== summary"
printf '%s\n' "${summary[@]}"
echo "fuzz: $passed passed, $failed failed"
exit "$status"
