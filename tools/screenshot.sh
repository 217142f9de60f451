#!/usr/bin/env bash
# Makes docs/recording.png: the recording of a multi-process run of the C road opened in the real
# Rerun viewer with emsus' default layout, headless (Xvfb and Mesa's software Vulkan). With
# `compare` as the third argument, the recording of `emsus compare` (passive and active side by
# side) instead.
#
#   tools/screenshot.sh [SCENARIO] [OUT.png] [run|compare]
#
# Installs what it needs when run as root: Debian's xvfb xauth mesa-vulkan-drivers libgl1-mesa-dri
# libegl1 libxkbcommon-x11-0, and the pinned Rerun CLI (tools/rerun-cli.sh).
set -euo pipefail
cd "$(dirname "$0")/.."
scenario="${1:-scenarios/c-grade-road.toml}"
out="${2:-docs/recording.png}"
command="${3:-run}"
case "$command" in
    run | compare) ;;
    *)
        echo "screenshot: the third argument is run or compare, not $command" >&2
        exit 2
        ;;
esac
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
rerun_cli="$(bash tools/rerun-cli.sh)"
run="$(mktemp -d)"
trap 'rm -rf "$run"' EXIT
cargo run --release --quiet -- "$command" "$scenario" --out "$run/run" >/dev/null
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
