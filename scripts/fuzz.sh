#!/usr/bin/env bash
# Builds the libFuzzer targets (fuzz/, clang, -DIDM_FUZZ=ON in build-fuzz/), writes seed corpora
# and runs every target for a fixed time. Fails when a target finds a crash, a sanitizer report,
# an exception other than InputError, a timeout or an out-of-memory; the input is kept as
# build-fuzz/crashes/<target>/crash-* (reproduce: build-fuzz/bin/<target> FILE).
#   scripts/fuzz.sh                      # every target, 60 s each
#   scripts/fuzz.sh --seconds 30         # 30 s each
#   scripts/fuzz.sh fuzz_npy fuzz_urdf   # only these
#   FUZZ_ARGS="-seed=1" scripts/fuzz.sh  # extra libFuzzer flags for every target
#   scripts/fuzz.sh --reader-tests       # instead: the file readers' unit tests (tests/datasets,
#                                        # tests/geometry) built on the same instrumented readers,
#                                        # run by CTest under ASan + UBSan (what CI runs)
# Corpora grow in build-fuzz/corpus/<target>/ across runs. Seeds: fuzz_make_seeds (the toolkit's
# own writers), the built-in robot's URDF and ../shared/robots URDFs, and `idm synth --episodes 1`
# output when an idm binary is there ($IDM, else build/bin/idm).
set -euo pipefail
cd "$(dirname "$0")/.."
ROOT=$PWD
SECS=60
READER_TESTS=0
TARGETS=()
while (($#)); do
  case "$1" in
    --seconds) SECS=$2; shift 2 ;;
    --seconds=*) SECS=${1#*=}; shift ;;
    --reader-tests) READER_TESTS=1; shift ;;
    -h|--help) sed -n '2,16p' "$0"; exit 0 ;;
    fuzz_*) TARGETS+=("$1"); shift ;;
    *) echo "fuzz.sh: unknown argument '$1'" >&2; exit 2 ;;
  esac
done
ALL=(fuzz_urdf fuzz_npy fuzz_proprio_h5 fuzz_masks fuzz_predictions fuzz_config fuzz_parquet)
((${#TARGETS[@]})) || TARGETS=("${ALL[@]}")
BUILD_DIR=${FUZZ_BUILD_DIR:-build-fuzz}
command -v clang++ >/dev/null || { echo "fuzz.sh: needs clang++ (apt install clang)" >&2; exit 1; }

if [[ ! -f "$BUILD_DIR/CMakeCache.txt" ]]; then
  GEN=()
  if command -v ninja >/dev/null; then GEN=(-G Ninja); fi
  CC=clang CXX=clang++ cmake -S . -B "$BUILD_DIR" "${GEN[@]}" -DIDM_FUZZ=ON \
    -DCMAKE_BUILD_TYPE=RelWithDebInfo "-DCMAKE_CXX_FLAGS_RELWITHDEBINFO=-O1 -g" \
    "-DCMAKE_C_FLAGS_RELWITHDEBINFO=-O1 -g" -DIDM_BUILD_TESTS=OFF -DIDM_BUILD_BENCH=OFF
fi
if ((READER_TESTS)); then
  cmake --build "$BUILD_DIR" -j "${JOBS:-$(nproc)}" --target test_readers_sanitized
  export ASAN_OPTIONS=${ASAN_OPTIONS:-detect_leaks=1:check_initialization_order=1:strict_init_order=1}
  export LSAN_OPTIONS=${LSAN_OPTIONS:-suppressions=$ROOT/scripts/sanitizers/lsan.supp:print_suppressions=0}
  export UBSAN_OPTIONS=${UBSAN_OPTIONS:-print_stacktrace=1:halt_on_error=1:suppressions=$ROOT/scripts/sanitizers/ubsan.supp}
  cd "$BUILD_DIR"
  exec ctest --output-on-failure -j "$(nproc)" -L sanitized_readers
fi
cmake --build "$BUILD_DIR" -j "${JOBS:-$(nproc)}" --target "${TARGETS[@]}" fuzz_make_seeds
BIN=$BUILD_DIR/bin

# ---- Seeds -----------------------------------------------------------------------------------
SEEDS=$BUILD_DIR/seeds
rm -rf "$SEEDS"
"$BIN/fuzz_make_seeds" "$SEEDS" >/dev/null
mkdir -p "$SEEDS/fuzz_urdf"
i=0
while IFS= read -r -d '' f; do
  cp "$f" "$SEEDS/fuzz_urdf/$((i++))_$(basename "$f")"
done < <(find geometry/robots tests ../shared/robots -name '*.urdf' -size -512k -print0 2>/dev/null)
IDM=${IDM:-build/bin/idm}
if [[ -x "$IDM" ]]; then
  SYNTH=$BUILD_DIR/synth
  rm -rf "$SYNTH"
  if "$IDM" synth --out "$SYNTH" --episodes 1 --size 64x48 >/dev/null 2>&1; then
    i=0
    while IFS= read -r -d '' f; do cp "$f" "$SEEDS/fuzz_proprio_h5/synth_$((i++)).h5"; done \
      < <(find "$SYNTH" -name proprio_stats.h5 -print0)
    while IFS= read -r -d '' f; do cp "$f" "$SEEDS/fuzz_masks/synth_$((i++)).h5"; done \
      < <(find "$SYNTH" -name robot_mask.h5 -size -1M -print0)
    while IFS= read -r -d '' f; do cp "$f" "$SEEDS/fuzz_npy/synth_$((i++)).npy"; done \
      < <(find "$SYNTH" -name '*.npy' -print0)
  else
    echo "fuzz.sh: '$IDM synth' failed; seeds from fuzz_make_seeds only" >&2
  fi
fi
for f in ../shared/agibot_samples/*/scripts/proprio_stats.h5; do
  [[ -f "$f" ]] && cp "$f" "$SEEDS/fuzz_proprio_h5/agibot_sample.h5"
done
i=0
while IFS= read -r -d '' f; do cp "$f" "$SEEDS/fuzz_parquet/sample_$((i++)).parquet"; done \
  < <(find ../shared/agibot_samples -name '*.parquet' -size -4M -print0 2>/dev/null)

# ---- Runs ------------------------------------------------------------------------------------
export ASAN_OPTIONS=${ASAN_OPTIONS:-detect_leaks=1:abort_on_error=0}
export LSAN_OPTIONS=${LSAN_OPTIONS:-suppressions=$ROOT/scripts/sanitizers/lsan.supp:print_suppressions=0}
export UBSAN_OPTIONS=${UBSAN_OPTIONS:-print_stacktrace=1:halt_on_error=1}
FAILED=()
for t in "${TARGETS[@]}"; do
  corpus=$BUILD_DIR/corpus/$t
  crashes=$BUILD_DIR/crashes/$t
  mkdir -p "$corpus" "$crashes"
  args=(-max_total_time="$SECS" -timeout=20 -rss_limit_mb=2048 -max_len=4194304
        -artifact_prefix="$crashes/" -print_final_stats=1)
  [[ -f "fuzz/${t#fuzz_}.dict" ]] && args+=(-dict="fuzz/${t#fuzz_}.dict")
  # Extra libFuzzer flags, e.g. FUZZ_ARGS="-seed=1" (later flags win).
  read -r -a extra <<<"${FUZZ_ARGS:-}"
  args+=("${extra[@]}")
  log=$BUILD_DIR/$t.log
  echo "== $t (${SECS} s)"
  touch "$log.start"
  if "$BIN/$t" "${args[@]}" "$corpus" "$SEEDS/$t" >"$log" 2>&1; then
    grep -E "^stat::number_of_executed_units|^#[0-9]+.*DONE" "$log" | tail -2 || true
  else
    echo "FAILED: $t (log: $log)"
    grep -E "INFO: Seed:|ERROR:|runtime error:|terminate called|what\(\)|Test unit written" "$log" | head -6
    # The input, for a CI log that is all one has: decode with `base64 -d > crash` and run
    # build-fuzz/bin/<target> crash.
    while IFS= read -r -d '' c; do
      if (($(stat -c %s "$c") <= 65536)); then
        echo "input $(basename "$c") (base64):"
        base64 -w 100 "$c"
      else
        echo "input $(basename "$c"): $(stat -c %s "$c") bytes, kept in $crashes/"
      fi
    done < <(find "$crashes" -type f -newer "$log.start" -print0)
    FAILED+=("$t")
  fi
done
if ((${#FAILED[@]})); then
  echo "fuzz.sh: ${#FAILED[@]} target(s) failed: ${FAILED[*]}" >&2
  exit 1
fi
echo "fuzz.sh: ${#TARGETS[@]} target(s), ${SECS} s each: no crash"
