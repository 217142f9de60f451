#!/usr/bin/env bash
# A picture of a recording in the real Rerun viewer with emsus' default layout, headless (Xvfb and
# Mesa's software Vulkan): the recording of a multi-process run of SCENARIO (default the C road),
# or with --compare the recording of `emsus compare` (passive and active side by side).
#
#   tools/screenshot.sh [--emsus BIN] [--out OUT.png] [--compare] [SCENARIO]
#
# BIN is the emsus binary to run (default: $CARGO_TARGET_DIR/release/emsus, else
# target/release/emsus; build it with `cargo build --release`). OUT.png defaults to
# docs/recording.png. Installs what it needs when run as root: Debian's xvfb xauth
# mesa-vulkan-drivers libgl1-mesa-dri libegl1 libxkbcommon-x11-0, and the pinned Rerun CLI
# (tools/rerun-cli.sh).
set -euo pipefail
here="$(cd "$(dirname "$0")/.." && pwd)"
emsus="${CARGO_TARGET_DIR:-$here/target}/release/emsus"
out="docs/recording.png"
command=run
scenario="$here/scenarios/c-grade-road.toml"
while [ $# -gt 0 ]; do
    case "$1" in
        --emsus) emsus="$2"; shift 2 ;;
        --out) out="$2"; shift 2 ;;
        --compare) command=compare; shift ;;
        -*) echo "screenshot: unknown option $1; see the head of $0" >&2; exit 2 ;;
        *) scenario="$1"; shift ;;
    esac
done
if [ ! -x "$emsus" ]; then
    echo "screenshot: no emsus binary at $emsus: build it (cargo build --release) or pass --emsus" >&2
    exit 2
fi
out="$(realpath -m "$out")"
packages=(xvfb xauth mesa-vulkan-drivers libgl1-mesa-dri libegl1 libxkbcommon-x11-0)
missing=()
for p in "${packages[@]}"; do
    dpkg -s "$p" >/dev/null 2>&1 || missing+=("$p")
done
if [ "${#missing[@]}" -gt 0 ]; then
    if [ "$(id -u)" -ne 0 ]; then
        echo "screenshot: install ${missing[*]} (apt-get install) first" >&2
        exit 1
    fi
    apt-get update -qq
    DEBIAN_FRONTEND=noninteractive apt-get install -y -qq "${missing[@]}"
fi
rerun_cli="$(bash "$here/tools/rerun-cli.sh")"
run="$(mktemp -d)"
trap 'rm -rf "$run"' EXIT
"$emsus" "$command" "$scenario" --out "$run/run" >/dev/null
mkdir -p "$(dirname "$out")"
# The viewer exits with 102 after writing the screenshot; the file is what counts.
rm -f "$out"
xvfb-run -a "$rerun_cli" "$run/run/recording.rrd" --screenshot-to "$out" \
    --window-size 1440x900 >"$run/viewer.log" 2>&1 || true
if [ ! -s "$out" ]; then
    echo "screenshot: the viewer wrote no picture; its log:" >&2
    cat "$run/viewer.log" >&2
    exit 1
fi
echo "wrote $out"
