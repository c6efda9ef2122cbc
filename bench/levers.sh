#!/usr/bin/env bash
# The levers table (issue 27): what each change to a trained IDM buys, alone and together, on the
# episodes a base run held out for validation (`idm eval --holdout`), never the eval split.
#
#   bench/levers.sh --base-run RUN --out DIR [--variants FILE] [--seeds 0,1,2] [--epochs E]
#                   [--idm build/bin/idm] [--only NAME,...] [--threads N]
#
# RUN is a finished `idm train` run (its model.json, train.json and dataset are the base; its
# val_fraction decides the held-out episodes, by episode id, so every variant is scored on the
# same episodes). FILE lists the variants, one per line, tab-separated:
#   name <TAB> jq filter on model.json <TAB> jq filter on train.json's options [<TAB> eval masks]
# ("." = unchanged; lines starting with # are comments; see bench/levers_default.tsv). Each
# variant is trained once per seed into DIR/runs/NAME/seedS and evaluated on the held-out
# episodes with the clean masks and with masks_corrupted (when the dataset has them); the
# constant predictor (mean of the base run's training episodes) is the floor row. Writes
# DIR/levers.md (mean ± sample std over seeds) and DIR/levers.tsv (one row per run), with the
# DFA weights' use from `idm orient` (normalised entropy of w_t, of the dominant angle across
# frames, and Cohen's kappa of the dominant angle against the mask's; n/a without DFA). Every step
# resumes: a finished run or eval is not redone, a killed one is resumed or redone.
set -euo pipefail

base_run="" out="" variants="" seeds="0,1,2" epochs="" idm="" only="" threads=""
here="$(cd "$(dirname "$0")" && pwd)"
while [[ $# -gt 0 ]]; do
  case "$1" in
    --base-run) base_run="$2"; shift 2 ;;
    --out) out="$2"; shift 2 ;;
    --variants) variants="$2"; shift 2 ;;
    --seeds) seeds="$2"; shift 2 ;;
    --epochs) epochs="$2"; shift 2 ;;
    --idm) idm="$2"; shift 2 ;;
    --only) only="$2"; shift 2 ;;
    --threads) threads="$2"; shift 2 ;;
    -h|--help) sed -n '2,20p' "$0"; exit 0 ;;
    *) echo "levers.sh: unknown argument '$1' (see --help)" >&2; exit 2 ;;
  esac
done
[[ -n "$base_run" && -n "$out" ]] || { echo "levers.sh: --base-run and --out are required" >&2; exit 2; }
[[ -n "$variants" ]] || variants="$here/levers_default.tsv"
[[ -n "$idm" ]] || idm="$here/../build/bin/idm"
command -v jq >/dev/null || { echo "levers.sh: needs jq (scripts/setup.sh installs it)" >&2; exit 1; }
for f in "$base_run/model.json" "$base_run/train.json" "$base_run/COMPLETE" "$variants"; do
  [[ -f "$f" ]] || { echo "levers.sh: $f: no such file (--base-run must be a finished run)" >&2; exit 1; }
done
data="$(jq -r '.options.data' "$base_run/train.json")"
[[ -d "$data" ]] || { echo "levers.sh: $base_run/train.json: options.data: '$data' is not a folder" >&2; exit 1; }
mkdir -p "$out/runs" "$out/configs"
thread_flags=()
[[ -n "$threads" ]] && thread_flags=(--threads "$threads")

log() { echo "[levers $(date +%H:%M:%S)] $*"; }
# The severe-mask-failure distance, null when the held-out episodes have no such frame.
severe='.subsets.severe_mask_failure | if (.frames // 0) > 0 then .l1 else null end'
# fmt FILE FILTER: a number with 3 decimals, n/a for null or a missing file.
fmt() {
  local v
  v=$([[ -f "$1" ]] && jq -r "($2) // \"null\"" "$1" || echo null)
  if [[ $v == null ]]; then echo n/a; else printf '%.3f' "$v"; fi
}

# eval_once EVAL_DIR ARGS...: idm eval unless EVAL_DIR/metrics.json exists.
eval_once() {
  local dir="$1"; shift
  [[ -f "$dir/metrics.json" ]] && return 0
  rm -rf "$dir"
  "$idm" eval "$@" --out "$dir" "${thread_flags[@]}" > "$dir.log" 2>&1 ||
    { echo "levers.sh: idm eval failed, see $dir.log" >&2; tail -5 "$dir.log" >&2; return 1; }
}

has_corrupted=0
[[ -n "$(find "$data" -maxdepth 4 -type d -name masks_corrupted -print -quit)" ]] && has_corrupted=1

log "floor: the constant predictor on the held-out episodes of $base_run"
eval_once "$out/constant" --reference constant --data "$data" --holdout "$base_run"
[[ $has_corrupted == 1 ]] &&
  eval_once "$out/constant_corrupted" --reference constant --data "$data" --holdout "$base_run" \
    --masks masks_corrupted

IFS=',' read -r -a seed_list <<< "$seeds"
rows="$out/levers.tsv"
printf 'variant\tseed\tlight_acc\tlight_acc_per_dim\tlight_l1\thv_acc\thv_acc_per_dim\thv_l1\theavy_l1\tcorrupted_heavy_l1\tsevere_l1\ttrain_min\tw_entropy\tdominant_entropy\tkappa_mask\n' > "$rows.tmp"
names=()
# The variants are read once, before anything runs: the file may be edited meanwhile.
mapfile -t variant_lines < "$variants"
for line in "${variant_lines[@]}"; do
  IFS=$'\t' read -r name model_filter train_filter eval_masks <<< "$line"
  [[ -z "$name" || "$name" == \#* ]] && continue
  if [[ -n "$only" && ",$only," != *",$name,"* ]]; then continue; fi
  names+=("$name")
  model_json="$out/configs/$name.model.json"
  jq "$model_filter" "$base_run/model.json" > "$model_json.tmp" && mv "$model_json.tmp" "$model_json"
  for seed in "${seed_list[@]}"; do
    run="$out/runs/$name/seed$seed"
    opts="$out/configs/$name.seed$seed.train.json"
    jq ".options | ($train_filter) | .seed = $seed | .data = \"$data\"" "$base_run/train.json" \
      ${epochs:+| jq ".epochs = $epochs"} > "$opts.tmp" && mv "$opts.tmp" "$opts"
    if [[ ! -f "$run/COMPLETE" ]]; then
      log "train $name seed $seed"
      resume=()
      [[ -f "$run/train.json" ]] && resume=(--resume)
      mkdir -p "$(dirname "$run")"
      start=$(date +%s)
      "$idm" train --data "$data" --model "$model_json" --options "$opts" --out "$run" \
        "${resume[@]}" "${thread_flags[@]}" > "$run.log" 2>&1 ||
        { echo "levers.sh: idm train $name seed $seed failed, see $run.log" >&2; tail -5 "$run.log" >&2; exit 1; }
      echo $(( $(date +%s) - start )) > "$run.seconds"
    fi
    log "eval $name seed $seed"
    eval_once "$run.eval" --run "$run" --data "$data" --holdout "$base_run" \
      ${eval_masks:+--masks "$eval_masks"}
    [[ $has_corrupted == 1 ]] &&
      eval_once "$run.eval_corrupted" --run "$run" --data "$data" --holdout "$base_run" \
        --masks masks_corrupted
    # Are the DFA weights used? idm orient on the clean-mask eval (models without DFA: n/a).
    if [[ ! -f "$run.orient/summary.json" ]]; then
      "$idm" orient --data "$data" --pred "$run.eval/predictions.h5" --out "$run.orient" \
        --mask-segments arms > "$run.orient.log" 2>&1 || rm -rf "$run.orient"
    fi
    o="$run.orient/summary.json"
    m="$run.eval/metrics.json"
    mc="$run.eval_corrupted/metrics.json"
    get() { jq -r "$2 // \"nan\"" "$1" 2>/dev/null || echo nan; }
    minutes=$(awk -v s="$(cat "$run.seconds" 2>/dev/null || echo nan)" 'BEGIN{printf "%.2f", s/60}')
    printf '%s\t%s\t%s\t%s\t%s\t%s\t%s\t%s\t%s\t%s\t%s\t%s\t%s\t%s\t%s\n' "$name" "$seed" \
      "$(get "$m" .subsets.light.acc)" "$(get "$m" .subsets.light.acc_per_dim)" \
      "$(get "$m" .subsets.light.l1)" "$(get "$m" .subsets.heavy_visible.acc)" \
      "$(get "$m" .subsets.heavy_visible.acc_per_dim)" "$(get "$m" .subsets.heavy_visible.l1)" \
      "$(get "$m" .subsets.heavy.l1)" \
      "$( [[ -f "$mc" ]] && get "$mc" .subsets.heavy.l1 || echo nan)" \
      "$( [[ -f "$mc" ]] && get "$mc" "$severe" || echo nan)" \
      "$minutes" "$(get "$o" .all.dfa_weights.w_entropy_mean)" \
      "$(get "$o" .all.dfa_weights.dominant_entropy)" "$(get "$o" .all.mask.kappa)" >> "$rows.tmp"
  done
done
mv "$rows.tmp" "$rows"

# The table: mean ± sample std over seeds per variant, the constant first.
c="$out/constant/metrics.json"
cc="$out/constant_corrupted/metrics.json"
{
  echo "Held-out validation episodes of \`$base_run\` (\`idm eval --holdout\`): $(jq -r .episodes "$c") episodes;"
  echo "seeds ${seeds}; written by \`bench/levers.sh --base-run $base_run --out $out --variants $variants --seeds $seeds${epochs:+ --epochs $epochs}\`."
  echo "× constant: distance over the constant predictor's in the same subset. Corrupted: evaluated with \`masks_corrupted\`."
  echo
  echo "| Variant | light acc ↑ | light acc-per-dim ↑ | light distance ↓ | heavy-visible acc ↑ | heavy-visible acc-per-dim ↑ | heavy-visible distance ↓ | heavy distance, clean masks ↓ | heavy distance, corrupted masks ↓ | severe frames, corrupted ↓ | train min | DFA weight entropy | dominant-angle entropy | κ vs mask orientation |"
  echo "|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|"
  printf '| *Constant (mean training pose)* | %s | %s | %s | %s | %s | %s | %s | %s | %s | | | | |\n' \
    "$(fmt "$c" .subsets.light.acc)" "$(fmt "$c" .subsets.light.acc_per_dim)" \
    "$(fmt "$c" .subsets.light.l1)" "$(fmt "$c" .subsets.heavy_visible.acc)" \
    "$(fmt "$c" .subsets.heavy_visible.acc_per_dim)" "$(fmt "$c" .subsets.heavy_visible.l1)" \
    "$(fmt "$c" .subsets.heavy.l1)" "$(fmt "$cc" .subsets.heavy.l1)" "$(fmt "$cc" "$severe")"
  for name in "${names[@]}"; do
    awk -F'\t' -v n="$name" -v cl="$(jq .subsets.light.l1 "$c")" -v ch="$(jq .subsets.heavy_visible.l1 "$c")" '
      function cell(i, ratio,   m, s, k, d) {
        for (k = 1; k <= cnt; ++k) if (v[k, i] == "nan" || v[k, i] == "null" || v[k, i] == "") return "n/a"
        m = 0; for (k = 1; k <= cnt; ++k) m += v[k, i]; m /= cnt
        s = 0; for (k = 1; k <= cnt; ++k) { d = v[k, i] - m; s += d * d }
        out = sprintf("%.3f", m)
        if (cnt > 1) out = out sprintf(" ± %.3f", sqrt(s / (cnt - 1)))
        if (ratio > 0) out = out sprintf(" (%.2f×)", m / ratio)
        return out
      }
      NR > 1 && $1 == n { ++cnt; for (i = 3; i <= 15; ++i) v[cnt, i] = $i }
      END {
        if (cnt == 0) exit
        printf "| %s | %s | %s | %s | %s | %s | %s | %s | %s | %s | %s | %s | %s | %s |\n", n, cell(3, 0), cell(4, 0),
          cell(5, cl), cell(6, 0), cell(7, 0), cell(8, ch), cell(9, 0), cell(10, 0), cell(11, 0), cell(12, 0),
          cell(13, 0), cell(14, 0), cell(15, 0)
      }' "$rows"
  done
} > "$out/levers.md.tmp"
mv "$out/levers.md.tmp" "$out/levers.md"
log "wrote $out/levers.md and $rows"
cat "$out/levers.md"
