#!/usr/bin/env bash
# Prints the path of the Rerun CLI of the pinned version (rerun-sdk on PyPI), installing it into a
# cached virtual environment first when it is not there yet. Used by the tests, .ci/run and
# tools/screenshot.sh, so that nothing is installed by hand.
set -euo pipefail
VERSION=0.36.3
VENV="${EMSUS_RERUN_VENV:-$HOME/.cache/emsus-venv}"
if ! "$VENV/bin/rerun" --version 2>/dev/null | grep -q "^rerun-cli $VERSION "; then
    echo "installing rerun-sdk==$VERSION into $VENV" >&2
    python3 -m venv "$VENV" >&2
    "$VENV/bin/pip" install --quiet "rerun-sdk==$VERSION" >&2
fi
echo "$VENV/bin/rerun"
