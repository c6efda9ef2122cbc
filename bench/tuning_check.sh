#!/usr/bin/env bash
# The tuning runs behind the default benchmark's size and budget (docs/RESULTS.md, "How the
# budget was chosen"). Everything runs on a *tuning* dataset of its own (synth seed 5), never on
# the benchmark of bench/reproduce_tables.sh (seed 0): the choices below were read from these
# runs' validation loss (episodes carved from the training split) and from the tuning dataset's
# own eval split. About 35 minutes on 2 cores.
#   bench/tuning_check.sh [OUT]        (default out/tuning-check; every step resumes or skips)
# Runs (StableIDM head from the cached features of the pretrained encoder, window stride 4):
#   base     100 episodes, pretrain 3 epochs, head 6 epochs
#   jit01    base + --feature-jitter 0.1;  jit03: + 0.3;  jit03e3: jit03 with 3 head epochs
#   beta01   base with smooth_l1_beta 0.1
#   enc6     base with the encoder pretrained 6 epochs
#   d300     300 episodes (encoder pretrained on them, 3 epochs), head 6 epochs
set -euo pipefail
cd "$(dirname "$0")/.."
OUT=${1:-out/tuning-check}
IDM=${IDM:-build/bin/idm}
mkdir -p "$OUT/opts" "$OUT/runs"
echo '{"window_stride": 4}' >"$OUT/opts/base.json"
echo '{"window_stride": 4, "smooth_l1_beta": 0.1}' >"$OUT/opts/beta.json"
resume() { [[ -e $1 ]] && echo --resume; true; }
data() {  # data DIR EPISODES
  [[ -f $1/episodes.csv ]] || "$IDM" synth --out "$1" --episodes "$2" --size 64x64 --seed 5
}
encoder() {  # encoder DATA OUT EPOCHS
  [[ -f $2.json ]] || "$IDM" pretrain --data "$1" --out "$2" --size 64x64 --epochs "$3" \
    $(resume "$2.work")
}
run() {  # run NAME DATA ENCODER EPOCHS OPTIONS [flags]
  local name=$1 d=$2 enc=$3 ep=$4 opts=$5; shift 5
  local r=$OUT/runs/$name
  [[ -f $r/COMPLETE ]] || "$IDM" train --data "$d" --model stableidm --encoder "$enc" --epochs "$ep" \
    --options "$opts" --out "$r" $(resume "$r") "$@"
  [[ -f $r.eval/metrics.json ]] || "$IDM" eval --run "$r" --data "$d" --out "$r.eval"
}
D100=$OUT/data100 D300=$OUT/data300
data "$D100" 100
data "$D300" 300
encoder "$D100" "$OUT/enc3/encoder.pt" 3
encoder "$D100" "$OUT/enc6/encoder.pt" 6
encoder "$D300" "$OUT/enc300/encoder.pt" 3
for d in "$D100" "$D300"; do
  [[ -f $d.constant/metrics.json ]] || "$IDM" eval --reference constant --data "$d" --out "$d.constant"
done
run base "$D100" "$OUT/enc3/encoder.pt" 6 "$OUT/opts/base.json"
run jit01 "$D100" "$OUT/enc3/encoder.pt" 6 "$OUT/opts/base.json" --feature-jitter 0.1
run jit03 "$D100" "$OUT/enc3/encoder.pt" 6 "$OUT/opts/base.json" --feature-jitter 0.3
run jit03e3 "$D100" "$OUT/enc3/encoder.pt" 3 "$OUT/opts/base.json" --feature-jitter 0.3
run beta01 "$D100" "$OUT/enc3/encoder.pt" 6 "$OUT/opts/beta.json"
run enc6 "$D100" "$OUT/enc6/encoder.pt" 6 "$OUT/opts/base.json"
run d300 "$D300" "$OUT/enc300/encoder.pt" 6 "$OUT/opts/base.json"
"$IDM" curves --run "$OUT"/runs/{base,jit01,jit03,beta01,enc6,d300} --out "$OUT/curves" --formats png
echo
echo "run | validation loss per epoch | tuning eval light / heavy-visible / absent: acc acc-per-dim distance (x constant)"
for name in constant100 constant300 base jit01 jit03 jit03e3 beta01 enc6 d300; do
  case $name in
    constant100) m=$D100.constant/metrics.json log="" c=$m ;;
    constant300) m=$D300.constant/metrics.json log="" c=$m ;;
    d300) m=$OUT/runs/$name.eval/metrics.json log=$OUT/runs/$name/log.jsonl c=$D300.constant/metrics.json ;;
    *) m=$OUT/runs/$name.eval/metrics.json log=$OUT/runs/$name/log.jsonl c=$D100.constant/metrics.json ;;
  esac
  python3 - "$name" "$m" "$c" "$log" <<'PY'
import json, sys
name, m, c, log = sys.argv[1:5]
s, k = json.load(open(m))["subsets"], json.load(open(c))["subsets"]
val = []
if log:
    for line in open(log):
        j = json.loads(line)
        if "val_loss" in j and float(j["epoch"]).is_integer():
            val.append(f'{j["val_loss"]:.3f}')
cells = []
for b in ("light", "heavy_visible", "absent"):
    x = s[b]
    cells.append(f'{x["acc"]:.3f} {x["acc_per_dim"]:.3f} {x["l1"]:.3f} ({x["l1"] / k[b]["l1"]:.2f}x)')
print(f'{name} | {" ".join(val) or "-"} | ' + " | ".join(cells))
PY
done
