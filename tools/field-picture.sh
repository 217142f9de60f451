#!/usr/bin/env bash
# Makes docs/magnet-field.png: B_y of the magnet model along the air gap (emsus magnet field), drawn
# with Pillow from the pinned tools' virtual environment (tools/rerun-cli.sh installs it).
set -euo pipefail
cd "$(dirname "$0")/.."
out="${1:-docs/magnet-field.png}"
rerun_cli="$(bash tools/rerun-cli.sh)"
python="$(dirname "$rerun_cli")/python"
summary="$(cargo run --release --quiet -- magnet field | sed -n 2p)"
cargo run --release --quiet -- magnet field --csv |
    "$python" tools/plot_field.py "B_y at mid-gap (r = 29.3 mm), B_r = 1.41 T: $summary" "$out"
echo "wrote $out"
