#!/usr/bin/env bash
# Install everything seamless-uav needs, from scratch: Debian's Ipopt for the
# cyipopt backend (needs root and apt-get), then the package with all extras.
set -euo pipefail
cd "$(dirname "$0")"
export PIP_DISABLE_PIP_VERSION_CHECK=1
APT_PACKAGES="coinor-libipopt-dev pkg-config liblapack-dev libblas-dev"
if command -v apt-get >/dev/null 2>&1; then
    if ! dpkg -s $APT_PACKAGES >/dev/null 2>&1; then
        SUDO=""
        [ "$(id -u)" -eq 0 ] || SUDO="sudo"
        $SUDO apt-get update -qq
        DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -qq $APT_PACKAGES >/dev/null
    fi
else
    echo "install.sh: no apt-get here; install Ipopt's headers and pkg-config yourself for cyipopt" >&2
fi
python3 -m pip install --quiet -e '.[all]'
