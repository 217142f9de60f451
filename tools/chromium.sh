#!/usr/bin/env bash
# Prints the path of the headless browser that the report test renders report.html with: Debian's
# chromium, pinned. As root the script installs that version when it is missing (apt-get); as
# another user it says what to install. Used by the tests and .ci/run, so nothing is installed by
# hand.
set -euo pipefail
VERSION="${EMSUS_CHROMIUM_VERSION:-156.0.8078.149-1~deb12u1}"
have="$(dpkg-query -W -f='${Version}' chromium 2>/dev/null || true)"
if [ "$have" != "$VERSION" ]; then
    if [ "$(id -u)" -ne 0 ]; then
        echo "chromium $VERSION is not installed (have: ${have:-none}); as root: apt-get install chromium=$VERSION" >&2
        exit 1
    fi
    echo "installing chromium=$VERSION" >&2
    export DEBIAN_FRONTEND=noninteractive
    apt-get install -y --no-install-recommends "chromium=$VERSION" >&2 || {
        apt-get update >&2
        apt-get install -y --no-install-recommends "chromium=$VERSION" >&2
    }
fi
command -v chromium
