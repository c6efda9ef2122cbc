#!/usr/bin/env bash
# Builds the toolkit (Release, build/) and runs the whole test suite with CTest.
#   scripts/test.sh              # build + every test
#   scripts/test.sh -R Urdf      # extra arguments go to ctest
# Tests that need ../shared/ (real robots and AgiBot samples) skip with a message when it is absent.
set -euo pipefail
cd "$(dirname "$0")/.."
BUILD_DIR=${BUILD_DIR:-build}
GEN=()
if command -v ninja >/dev/null; then GEN=(-G Ninja); fi
if [[ ! -f "$BUILD_DIR/CMakeCache.txt" ]]; then
  cmake -S . -B "$BUILD_DIR" "${GEN[@]}" -DCMAKE_BUILD_TYPE=Release ${CMAKE_ARGS:-}
fi
cmake --build "$BUILD_DIR" -j "$(nproc)"
cd "$BUILD_DIR"
ctest --output-on-failure -j "$(nproc)" "$@"
