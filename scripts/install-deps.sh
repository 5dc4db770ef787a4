#!/usr/bin/env bash
# Installs the Debian 12 packages Helio needs, only those that are missing. Run as root.
set -euo pipefail

packages=(
  build-essential cmake pkg-config ninja-build git
  libpcl-dev libopenmpi-dev openmpi-bin liboctomap-dev libdynamicedt3d-dev libcgal-dev libeigen3-dev
  libassimp-dev libompl-dev libcitygml-dev libosmium2-dev zlib1g-dev libbz2-dev libexpat1-dev
  libproj-dev proj-data libgdal-dev liberfa-dev nlohmann-json3-dev libcli11-dev libspdlog-dev libtbb-dev
  libasio-dev libssl-dev libcairo2-dev clang-14 libfuzzer-14-dev libgtest-dev libgmock-dev libbenchmark-dev
  libclang-rt-14-dev clang-format redis-server redis-tools jq
  # The viewer: HTTP by cpp-httplib, its browser tests in Debian's chromium (docs/viewer.md).
  libcpp-httplib-dev chromium
  # The Python client and its tests, for Debian's own interpreter /usr/bin/python3 (python/).
  python3-pytest python3-numpy python3-matplotlib python3-pip python3-venv
)
# Node.js and npm build the viewer's page; a machine that already has them (any packaging) keeps
# them, a bare Debian 12 gets Debian's.
if ! command -v npm >/dev/null 2>&1; then
  packages+=(nodejs npm)
fi

missing=()
for p in "${packages[@]}"; do
  if ! dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed"; then
    missing+=("$p")
  fi
done

# The viewer's npm packages (three.js, playwright-core), defined here, run at the end.
viewer_npm_ci() {
  local viewer
  viewer="$(cd "$(dirname "$0")/.." && pwd)/viewer"
  # npm ci from the pinned package-lock.json, at set-up time: the npm registry is reachable here
  # (and in CI), the cmake build is not to fetch anything. Only when node_modules is missing or
  # older than the lock file. No browser download: the tests drive Debian's chromium.
  if [ ! -f "$viewer/node_modules/.package-lock.json" ] ||
     [ "$viewer/package-lock.json" -nt "$viewer/node_modules/.package-lock.json" ]; then
    echo "install-deps: npm ci in $viewer"
    (cd "$viewer" && PLAYWRIGHT_SKIP_BROWSER_DOWNLOAD=1 npm ci --no-audit --no-fund)
  fi
}

if [ ${#missing[@]} -eq 0 ]; then
  echo "install-deps: all ${#packages[@]} packages present"
  viewer_npm_ci
  exit 0
fi

echo "install-deps: installing ${#missing[@]} missing packages: ${missing[*]}"
if [ "$(id -u)" -ne 0 ]; then
  echo "install-deps: must run as root to install packages" >&2
  exit 1
fi
export DEBIAN_FRONTEND=noninteractive
apt-get update -qq
apt-get install -y -qq --no-install-recommends "${missing[@]}"
viewer_npm_ci
