#!/usr/bin/env bash
# Prints the path of the headless browser that the report test renders report.html with: Debian's
# chromium, pinned to the versions below (newest first; EMSUS_CHROMIUM_VERSION names one). As root
# the script installs the newest of them the archive still has when none is installed (Debian's
# security archive keeps only its latest build, so a pin of one version alone breaks when the next
# comes out); as another user it says what to install. Used by the tests and .ci/run, so nothing is
# installed by hand.
set -euo pipefail
VERSIONS="${EMSUS_CHROMIUM_VERSION:-156.0.8078.159-1~deb12u1 156.0.8078.149-1~deb12u1 150.0.7871.100-1~deb12u1}"
have="$(dpkg-query -W -f='${Version}' chromium 2>/dev/null || true)"
pinned() {
    for v in $VERSIONS; do
        [ "$1" = "$v" ] && return 0
    done
    return 1
}
if ! pinned "$have"; then
    if [ "$(id -u)" -ne 0 ]; then
        echo "chromium ${VERSIONS%% *} is not installed (have: ${have:-none}); as root: apt-get install chromium=${VERSIONS%% *}" >&2
        exit 1
    fi
    export DEBIAN_FRONTEND=noninteractive
    available() { apt-cache madison chromium 2>/dev/null | awk -F'|' '{gsub(/ /, "", $2); print $2}'; }
    pick() {
        local all
        all="$(available)"
        for v in $VERSIONS; do
            if printf '%s\n' "$all" | grep -qxF "$v"; then
                echo "$v"
                return 0
            fi
        done
        return 1
    }
    version="$(pick)" || { apt-get update >&2; version="$(pick)"; } || {
        echo "chromium: none of the pinned versions ($VERSIONS) is in the archive; apt has: $(available | tr '\n' ' ')" >&2
        exit 1
    }
    echo "installing chromium=$version" >&2
    apt-get install -y --no-install-recommends "chromium=$version" "chromium-common=$version" >&2
fi
command -v chromium
