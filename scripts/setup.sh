#!/usr/bin/env bash
# One-command setup on Debian 12: installs every package the toolkit needs, then configures and
# builds Release into build/. Idempotent: rerunning only installs what is missing and rebuilds
# what changed.
#   scripts/setup.sh            # install + build
#   scripts/setup.sh --no-build # install only
#   BUILD_DIR=out scripts/setup.sh
set -euo pipefail
cd "$(dirname "$0")/.."

PACKAGES=(
  build-essential cmake ninja-build ccache pkg-config git
  libtorch-dev libopenblas0-pthread
  libeigen3-dev libopencv-dev ffmpeg
  libpcl-dev libcgal-dev libgmp-dev libmpfr-dev liboctomap-dev
  libassimp-dev liburdfdom-dev liburdfdom-headers-dev libconsole-bridge-dev libtinyxml-dev
  libhdf5-dev
  libmujoco-dev
  libthrift-dev libsnappy-dev libzstd-dev zlib1g-dev
  libegl-dev libgl-dev libegl-mesa0 libgl1-mesa-dri libepoxy-dev
  nlohmann-json3-dev libcli11-dev libspdlog-dev libfmt-dev
  libgtest-dev libgmock-dev libbenchmark-dev
  gnuplot-nox python3-torch jq
  clang libclang-rt-14-dev clang-format
  chromium
  libjs-three
)

missing=()
for p in "${PACKAGES[@]}"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done
if ((${#missing[@]})); then
  SUDO=""
  if [[ $(id -u) -ne 0 ]]; then SUDO="sudo"; fi
  echo "setup: installing ${#missing[@]} packages: ${missing[*]}"
  $SUDO apt-get update
  DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y --no-install-recommends "${missing[@]}"
else
  echo "setup: all ${#PACKAGES[@]} packages present"
fi

# hyparquet, the independent Parquet reader of tests/parquet (parquet_hyparquet_test), pinned by
# tools/node/package-lock.json; only where node and npm are installed (the test skips otherwise).
if command -v node >/dev/null && command -v npm >/dev/null; then
  if [[ ! -f tools/node/node_modules/.package-lock.json ||
        tools/node/package-lock.json -nt tools/node/node_modules/.package-lock.json ]]; then
    echo "setup: npm ci in tools/node (hyparquet)"
    npm ci --prefix tools/node --no-audit --no-fund || echo "setup: npm ci failed; parquet_hyparquet_test will skip" >&2
  fi
fi

if [[ "${1:-}" == "--no-build" ]]; then exit 0; fi

BUILD_DIR=${BUILD_DIR:-build}
GEN=()
if command -v ninja >/dev/null; then GEN=(-G Ninja); fi
if [[ ! -f "$BUILD_DIR/CMakeCache.txt" ]]; then
  cmake -S . -B "$BUILD_DIR" "${GEN[@]}" -DCMAKE_BUILD_TYPE=Release ${CMAKE_ARGS:-}
fi
cmake --build "$BUILD_DIR" -j "$(nproc)"
echo "setup: built into $BUILD_DIR/ (try: $BUILD_DIR/bin/idm --help)"
