#!/usr/bin/env bash
# Builds the toolkit (Release, build/) and runs the whole test suite with CTest.
#   scripts/test.sh              # build + every test
#   scripts/test.sh -R Urdf      # extra arguments go to ctest
#   scripts/test.sh --sanitize   # the same under ASan + UBSan, in build-asan/ (-O1 -g, asserts on;
#                                # docs/RELIABILITY.md, "Sanitizers")
# Tests that need ../shared/ (real robots and AgiBot samples) skip with a message when it is absent.
set -euo pipefail
cd "$(dirname "$0")/.."
SANITIZE=0
if [[ "${1:-}" == "--sanitize" ]]; then
  SANITIZE=1
  shift
fi
CONFIG=(-DCMAKE_BUILD_TYPE=Release)
if ((SANITIZE)); then
  BUILD_DIR=${BUILD_DIR:-build-asan}
  CONFIG=(-DCMAKE_BUILD_TYPE=RelWithDebInfo "-DCMAKE_CXX_FLAGS_RELWITHDEBINFO=-O1 -g"
    "-DCMAKE_C_FLAGS_RELWITHDEBINFO=-O1 -g" "-DIDM_SANITIZE=address;undefined"
    -DIDM_BUILD_BENCH=OFF)
  SUPP=$PWD/scripts/sanitizers
  # Leaks: only third-party frames are suppressed (lsan.supp). UBSan findings abort the test.
  export ASAN_OPTIONS=${ASAN_OPTIONS:-detect_leaks=1:check_initialization_order=1:strict_init_order=1:detect_stack_use_after_return=0}
  export LSAN_OPTIONS=${LSAN_OPTIONS:-suppressions=$SUPP/lsan.supp:print_suppressions=0}
  export UBSAN_OPTIONS=${UBSAN_OPTIONS:-print_stacktrace=1:halt_on_error=1:suppressions=$SUPP/ubsan.supp}
fi
BUILD_DIR=${BUILD_DIR:-build}
GEN=()
if command -v ninja >/dev/null; then GEN=(-G Ninja); fi
if [[ ! -f "$BUILD_DIR/CMakeCache.txt" ]]; then
  cmake -S . -B "$BUILD_DIR" "${GEN[@]}" "${CONFIG[@]}" ${CMAKE_ARGS:-}
fi
cmake --build "$BUILD_DIR" -j "$(nproc)"
cd "$BUILD_DIR"
ctest --output-on-failure -j "$(nproc)" "$@"
