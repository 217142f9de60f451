#!/usr/bin/env bash
# Counts the instructions of the two speed benchmarks (docs/performance.md) with callgrind: the
# same count on every run of one binary, whatever else the machine is doing (its wall clock moves
# 2-3x between sessions here). Compare two binaries by their counts, and time them side by side.
#
#   tools/instructions.sh [EMSUS_BINARY]
#
# Prints the instructions of a 120 s class C run in process, start to exit (`emsus run
# scenarios/c-grade-road.toml --set duration_s=120 --in-process --no-record`), and those of the
# stepping of `emsus bench --in-process` (five runs of 5 001 steps with the metrics) a step.
# Installs valgrind when run as root and it is missing.
set -euo pipefail
cd "$(dirname "$0")/.."
emsus="${1:-${CARGO_TARGET_DIR:-$HOME/.cache/emsus-target}/release/emsus}"
if [ ! -x "$emsus" ]; then
    echo "instructions: no emsus binary at $emsus (cargo build --release first, or pass its path)" >&2
    exit 2
fi
if ! command -v valgrind >/dev/null; then
    if [ "$(id -u)" -ne 0 ]; then
        echo "instructions: install valgrind (apt-get install valgrind) first" >&2
        exit 1
    fi
    apt-get install -y -q valgrind >/dev/null
fi
work="$(mktemp -d)"
trap 'rm -rf "$work"' EXIT

# Total instructions of the program, and the inclusive instructions of one function: the
# largest of its lines, the call into it (what it inlined is counted under other files too).
total() { callgrind_annotate "$1" 2>/dev/null | awk '/PROGRAM TOTALS/ { gsub(",", "", $1); print $1 }'; }
inclusive() {
    callgrind_annotate --inclusive=yes "$1" 2>/dev/null |
        awk -v f="$2" 'index($0, f) { gsub(",", "", $1); if ($1 + 0 > max) max = $1 + 0 } END { print max }'
}

valgrind --tool=callgrind --callgrind-out-file="$work/run.out" "$emsus" run \
    scenarios/c-grade-road.toml --set duration_s=120 --in-process --no-record \
    --out "$work/run" >/dev/null 2>&1
run="$(total "$work/run.out")"
valgrind --tool=callgrind --callgrind-out-file="$work/bench.out" "$emsus" bench --in-process \
    >/dev/null 2>&1
stepping="$(inclusive "$work/bench.out" "::runner::Simulation::run")"
awk -v run="$run" -v stepping="$stepping" 'BEGIN {
    printf "120 s C run, start to exit: %.1f M instructions (%.0f a step of 120 001)\n", run / 1e6, run / 120001
    printf "stepping (bench --in-process, 5 x 5 001 steps): %.0f instructions a step\n", stepping / 25005
}'
