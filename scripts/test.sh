#!/usr/bin/env bash
# Builds the toolkit (Release, build/) and runs the whole test suite with CTest.
#   scripts/test.sh              # build + every test
#   scripts/test.sh -R Urdf      # extra arguments go to ctest
#   scripts/test.sh --sanitize   # the same under ASan + UBSan, in build-asan/ (-O1 -g, asserts on;
#                                # docs/RELIABILITY.md, "Sanitizers")
#   scripts/test.sh --sanitize --torch-free
#                                # only the tests that link no libtorch (geometry, viz, datasets:
#                                # the file readers among them), what CI runs under the sanitizers
# Tests that need ../shared/ (real robots and AgiBot samples) skip with a message when it is absent.
set -euo pipefail
cd "$(dirname "$0")/.."
SANITIZE=0
TORCH_FREE=0
while [[ "${1:-}" == "--sanitize" || "${1:-}" == "--torch-free" ]]; do
  [[ "$1" == "--sanitize" ]] && SANITIZE=1
  [[ "$1" == "--torch-free" ]] && TORCH_FREE=1
  shift
done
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
if ((TORCH_FREE)); then
  cmake --build "$BUILD_DIR" -j "$(nproc)" --target torch_free_tests
  cd "$BUILD_DIR"
  ctest --output-on-failure -j "$(nproc)" -L "$(cat torch_free_tests.regex)" "$@"
else
  cmake --build "$BUILD_DIR" -j "$(nproc)"
  cd "$BUILD_DIR"
  ctest --output-on-failure -j "$(nproc)" "$@"
fi
