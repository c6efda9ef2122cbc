#!/usr/bin/env bash
# CTest levers_quick: bench/levers.sh end to end on tiny data (the pipeline, not the numbers): a
# base run of the tiny preset, two variants x two seeds scored on its held-out episodes, and the
# table with its floor row, one row per variant with a seed spread, and the DFA columns (n/a for
# the variant without DFA). Usage: levers_quick_test.sh OUT IDM
set -euo pipefail
OUT=$1 IDM=$2
rm -rf "$OUT"
mkdir -p "$OUT"
"$IDM" synth --out "$OUT/data" --episodes 6 --size 32x32 --seed 3 > "$OUT/synth.log" 2>&1
echo '{"window_stride": 4, "val_fraction": 0.4, "batch_size": 4}' > "$OUT/opts.json"
"$IDM" train --data "$OUT/data" --model stableidm --preset tiny --steps 6 --options "$OUT/opts.json" \
  --out "$OUT/base" --threads 1 > "$OUT/base.log" 2>&1
printf 'base\t.\t.\nbeta0.1_no_dfa\t.use_dfa = false\t.smooth_l1_beta = 0.1\n' > "$OUT/variants.tsv"
bash "$(dirname "$0")/levers.sh" --base-run "$OUT/base" --out "$OUT/levers" --variants "$OUT/variants.tsv" \
  --seeds 0,1 --idm "$IDM" --threads 1 > "$OUT/levers.log" 2>&1 || { tail -20 "$OUT/levers.log"; exit 1; }
L=$OUT/levers/levers.md
fail=0
expect() {  # expect "what" PATTERN: a line of levers.md matches the extended regex PATTERN
  if ! grep -Eq -- "$2" "$L"; then echo "FAIL: $L has no $1 (/$2/)" >&2; fail=1; fi
}
expect "floor row" '^\| \*Constant \(mean training pose\)\* \| [0-9]'
expect "base row with a seed spread" '^\| base \| [0-9.]+ ± [0-9.]+ \|'
expect "a DFA entropy for the DFA model" '^\| base \|.*\| [0-9.]+ ± [0-9.]+ \| [0-9.]+ ± [0-9.]+ \| -?[0-9.]+ ± [0-9.]+ \|$'
expect "n/a DFA columns without DFA" '^\| beta0.1_no_dfa \|.*\| n/a \| n/a \| n/a \|$'
expect "held-out episodes named" 'idm eval --holdout'
[[ $(grep -c . "$OUT/levers/levers.tsv") == 5 ]] || { echo "FAIL: levers.tsv has not 4 runs" >&2; fail=1; }
# A rerun redoes nothing (every run and eval is there) and writes the same table.
cp "$L" "$OUT/first.md"
bash "$(dirname "$0")/levers.sh" --base-run "$OUT/base" --out "$OUT/levers" --variants "$OUT/variants.tsv" \
  --seeds 0,1 --idm "$IDM" --threads 1 > "$OUT/rerun.log" 2>&1
if grep -q "\] train " "$OUT/rerun.log"; then echo "FAIL: the rerun trained again" >&2; fail=1; fi
cmp -s "$L" "$OUT/first.md" || { echo "FAIL: the rerun's table differs" >&2; fail=1; }
exit $fail
