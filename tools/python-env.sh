#!/usr/bin/env bash
# Prints the path of the Python that runs emsus's Python controllers: a cached virtual environment
# with the pinned iceoryx2 binding (tools/python/requirements.txt), made the first time. Used by
# emsus itself (unless EMSUS_PYTHON names another Python), the tests and .ci/run, so that nothing is
# installed by hand.
set -euo pipefail
here="$(cd "$(dirname "$0")" && pwd)"
requirements="$here/python/requirements.txt"
VENV="${EMSUS_PYTHON_VENV:-$HOME/.cache/emsus-python}"
stamp="$VENV/.emsus-requirements"
if ! cmp -s "$requirements" "$stamp" 2>/dev/null || ! "$VENV/bin/python" -c "import iceoryx2" 2>/dev/null; then
    echo "installing $(grep -v '^#' "$requirements" | tr '\n' ' ')into $VENV" >&2
    python3 -m venv "$VENV" >&2
    "$VENV/bin/pip" install --quiet --disable-pip-version-check -r "$requirements" >&2
    cp "$requirements" "$stamp"
fi
echo "$VENV/bin/python"
