#!/usr/bin/env bash
# The learning check of the fifth session (docs/BENCHMARKS.md "The default path end to end"): the default path
# benchmark, for StableIDM and the ResNet baseline, with the constant and nearest-neighbour
# reference rows and a second synth variant (another scene seed, stronger light and camera
# jitter) to check that the ordering of the methods holds. About 8 minutes on 2 cores.
#   bench/learning_check.sh [OUT]        (default out/learning-check; every step resumes or skips)
set -euo pipefail
cd "$(dirname "$0")/.."
OUT=${1:-out/learning-check}
IDM=${IDM:-build/bin/idm}
D=$OUT/data V=$OUT/data_variant E=$OUT
mkdir -p "$OUT"
echo '{"window_stride": 4}' >"$OUT/train_options.json"
[[ -f $D/episodes.csv ]] || "$IDM" synth --out "$D" --episodes 100 --size 64x64
[[ -f $E/enc.pt.json ]] || "$IDM" pretrain --data "$D" --out "$E/enc.pt" --size 64x64 --epochs 2 \
  $([[ -d $E/enc.pt.work ]] && echo --resume)
[[ -f $E/constant/metrics.json ]] || "$IDM" eval --reference constant --data "$D" --out "$E/constant"
[[ -f $E/nearest/metrics.json ]] ||
  "$IDM" eval --reference nearest --encoder "$E/enc.pt" --data "$D" --out "$E/nearest"
for m in stableidm resnet; do
  [[ -f $E/$m/COMPLETE ]] || "$IDM" train --data "$D" --model "$m" --encoder "$E/enc.pt" --epochs 3 \
    --options "$OUT/train_options.json" --out "$E/$m" $([[ -d $E/$m ]] && echo --resume)
  [[ -f $E/eval_$m/metrics.json ]] || "$IDM" eval --run "$E/$m" --data "$D" --out "$E/eval_$m"
done
[[ -f $V/episodes.csv ]] || "$IDM" synth --out "$V" --episodes 40 --size 64x64 --seed 11 \
  --scene-seed 7 --light-jitter 1.5 --camera-jitter 2 --eval-fraction 0.5
[[ -f $E/variant_constant/metrics.json ]] ||
  "$IDM" eval --reference constant --data "$V" --out "$E/variant_constant"
for m in stableidm resnet; do
  [[ -f $E/variant_$m/metrics.json ]] || "$IDM" eval --run "$E/$m" --data "$V" --out "$E/variant_$m"
done
for e in constant nearest eval_stableidm eval_resnet variant_constant variant_stableidm variant_resnet; do
  python3 - "$E/$e/metrics.json" "$e" <<'PY'
import json, sys
j = json.load(open(sys.argv[1])); s = j["subsets"]
cells = []
for k in ("light", "heavy", "heavy_visible", "absent"):
    m = s.get(k, {})
    cells.append("n/a" if not m.get("frames") else f'{m["acc"]:.3f} {m["acc_per_dim"]:.3f} {m["l1"]:.3f}')
print(f"{sys.argv[2]:18s} | " + " | ".join(cells))
PY
done
