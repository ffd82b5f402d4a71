#!/usr/bin/env bash
# Installs the Debian packages vtvl builds from, where they are missing.
# Idempotent; needs root (or sudo) only when something is missing.
set -euo pipefail
pkgs=(build-essential cmake ninja-build pkg-config git python3-venv
      libeigen3-dev libsuitesparse-dev libnlopt-dev liblcm-dev liblcm-bin
      nlohmann-json3-dev libgtest-dev libbenchmark-dev libglib2.0-dev
      iproute2 util-linux chromium chromium-driver)
missing=()
for p in "${pkgs[@]}"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done
if [ ${#missing[@]} -eq 0 ]; then exit 0; fi
echo "install-deps: installing ${missing[*]}"
SUDO=""
[ "$(id -u)" -eq 0 ] || SUDO=sudo
export DEBIAN_FRONTEND=noninteractive
$SUDO apt-get update -qq
$SUDO apt-get install -y -qq --no-install-recommends "${missing[@]}"
