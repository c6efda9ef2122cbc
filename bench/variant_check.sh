#!/usr/bin/env bash
# The second synth variant of docs/RESULTS.md: the seed-0 models of a finished
# bench/reproduce_tables.sh run (not retrained) evaluated on another benchmark draw (other
# scene seed, 1.5x lighting and 2x camera jitter), to check that the ordering of the methods
# holds. About 5 minutes on 2 cores.
#   bench/variant_check.sh [OUT]   (OUT of reproduce_tables.sh, default out/reproduce-full;
#                                   writes OUT/variant/; every step skips when done)
set -euo pipefail
cd "$(dirname "$0")/.."
OUT=${1:-out/reproduce-full}
IDM=${IDM:-build/bin/idm}
V=$OUT/variant
MODELS=(resnet anypos vidar stableidm stableidm-no-refinement stableidm-no-dfa stableidm-no-tdr
        stableidm-no-mask)
[[ -d $OUT/runs/seed-0 ]] || { echo "variant_check.sh: no $OUT/runs/seed-0 (run bench/reproduce_tables.sh first)" >&2; exit 2; }
[[ -f $V/data/episodes.csv ]] || "$IDM" synth --out "$V/data" --episodes 60 --seed 11 \
  --scene-seed 7 --light-jitter 1.5 --camera-jitter 2 --eval-fraction 0.5
[[ -f $V/constant/metrics.json ]] || "$IDM" eval --reference constant --data "$V/data" --out "$V/constant"
for m in "${MODELS[@]}"; do
  [[ -f $V/$m/metrics.json ]] || "$IDM" eval --run "$OUT/runs/seed-0/$m/train" --data "$V/data" --out "$V/$m"
done
echo
echo "| Method | light | heavy | heavy-visible | absent |"
echo "|---|---|---|---|---|"
for m in constant "${MODELS[@]}"; do
  python3 - "$V/$m/metrics.json" "$V/constant/metrics.json" "$m" <<'PY'
import json, sys
s = json.load(open(sys.argv[1]))["subsets"]; c = json.load(open(sys.argv[2]))["subsets"]
cells = []
for k in ("light", "heavy", "heavy_visible", "absent"):
    x = s[k]
    if not x.get("frames"):
        cells.append("n/a"); continue
    r = "" if sys.argv[3] == "constant" else f' ({x["l1"] / c[k]["l1"]:.2f}x)'
    cells.append(f'{x["acc"]:.3f} / {x["acc_per_dim"]:.3f} / {x["l1"]:.3f}{r}' +
                 (f' ({x["frames"]})' if sys.argv[3] == "constant" else ""))
print(f"| {sys.argv[3]} | " + " | ".join(cells) + " |")
PY
done
