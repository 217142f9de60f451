#!/usr/bin/env bash
# Makes docs/magnet-field.png (or OUT.png): B_y of the magnet model along the air gap (`emsus magnet
# field`), drawn with Pillow from the pinned tools' virtual environment (tools/rerun-cli.sh
# installs it).
#
#   tools/field-picture.sh [--emsus BIN] [OUT.png]
#
# BIN defaults to $CARGO_TARGET_DIR/release/emsus, else target/release/emsus.
set -euo pipefail
here="$(cd "$(dirname "$0")/.." && pwd)"
emsus="${CARGO_TARGET_DIR:-$here/target}/release/emsus"
if [ "${1:-}" = "--emsus" ]; then
    emsus="$2"
    shift 2
fi
out="${1:-$here/docs/magnet-field.png}"
if [ ! -x "$emsus" ]; then
    echo "field-picture: no emsus binary at $emsus: build it (cargo build --release) or pass --emsus" >&2
    exit 2
fi
rerun_cli="$(bash "$here/tools/rerun-cli.sh")"
python="$(dirname "$rerun_cli")/python"
summary="$("$emsus" magnet field | sed -n 2p)"
"$emsus" magnet field --csv |
    "$python" "$here/tools/plot_field.py" "B_y at mid-gap (r = 29.3 mm), B_r = 1.41 T: $summary" "$out"
echo "wrote $out"
