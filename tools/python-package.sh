#!/usr/bin/env bash
# Installs emsus's Python package (tools/python: the compiled core by maturin, the bus controller
# modules) into the project's Python environment (tools/python-env.sh), when its sources changed
# since the last install, and prints that Python. Used by the tests and .ci/run; by hand:
# `pip install ./tools/python` into a Python of your own.
set -euo pipefail
here="$(cd "$(dirname "$0")" && pwd)"
root="$(cd "$here/.." && pwd)"
python="$(bash "$here/python-env.sh")"
venv="$(cd "$(dirname "$python")/.." && pwd)"
stamp="$venv/.emsus-package"
# Everything the core is built from: the Rust sources and manifests, the package's Python files.
sources="$(cd "$root" && find Cargo.toml Cargo.lock shared math processes tools/run tools/python fmi \
    \( -name '*.rs' -o -name 'Cargo.toml' -o -name '*.py' -o -name 'pyproject.toml' -o -name '*.c' \) \
    -not -path '*/tests/*' -print0 | sort -z | xargs -0 sha256sum | sha256sum | cut -d' ' -f1)"
if [ "$(cat "$stamp" 2>/dev/null)" != "$sources" ] || ! "$python" -c "import emsus._core" 2>/dev/null; then
    echo "installing the emsus Python package into $venv" >&2
    # maturin from the pinned environment (no download); the build shares CARGO_TARGET_DIR.
    PATH="$venv/bin:$PATH" "$python" -m pip install --quiet --disable-pip-version-check --no-build-isolation --no-deps \
        "$root/tools/python" >&2
    echo "$sources" > "$stamp"
fi
echo "$python"
