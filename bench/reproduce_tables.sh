#!/usr/bin/env bash
# Reproduces the paper's Table 1 and Table 2 on the synthetic benchmark and writes RESULTS.md
# (docs/RESULTS.md explains every column). Everything goes through the idm CLI, so each step can be
# rerun by hand:
#
#   idm synth    the benchmark (full: 200 episodes, ten tasks, 80/20 split, 20 % with corrupted masks)
#   idm pretrain one shared frozen encoder (arm-part segmentation of the train split's masks)
#   idm train    all eight models of Table 1 with --encoder: heads trained from its cached features,
#                identical data, epochs and seed (per seed)
#   idm eval     each run on the eval split, with the clean masks (Table 1) and with masks_corrupted
#                (Table 2: the severe-mask-failure frames vs all frames); --reference constant:
#                the mean training pose for every eval frame, Table 1's floor row
#   idm geomerr  3D end-effector errors and swept-volume IoU of every model
#   idm smooth   smoothness (SPARC, LDLJ, jitter) of predicted vs ground-truth trajectories
#   idm figures  the paper's figures over all models
#   idm curves   train and validation loss of the seed-0 runs (loss_curves.png)
#   idm perturb  the eval split under each generated-video artifact at each severity (and at 0:
#                decoded and re-encoded only), then idm eval of the seed-0 runs of
#                --perturb-models on each: the robustness curves and tables (docs/PERTURB.md)
#   idm replay   the eval episodes in MuJoCo: ground truth (the control), the constant reference
#                (the floor) and every run's eval predictions replayed open-loop, task success
#                per template (docs/REPLAY.md); then the robustness evals on the perturbed videos
#                of the --replay-perturbed kinds that hurt most; env REPLAY_STEP=none skips it
#   reproduce_results  assembles RESULTS.md (bench/reproduce_results.cpp)
#
# Usage:
#   bench/reproduce_tables.sh                 # full run (see docs/RESULTS.md for its time), writes
#                                             # docs/RESULTS.md and docs/results/*.png
#   bench/reproduce_tables.sh --quick         # smoke test of the pipeline (minutes; numbers mean
#                                             # nothing), writes OUT/RESULTS.md only
#   options: --out DIR (default out/reproduce-full or out/reproduce-quick), --steps N (default: none,
#            the budget is EPOCHS passes over the training windows: full 5, quick 1; env EPOCHS),
#            --image-size N (full: 64; the model preset's input size is used when empty in quick),
#            --seeds N (full: 3; seeds 0..N-1 for the models in --seed-models, default stableidm and
#            resnet; seed 0 for all the others),
#            --seed-models a,b,..., --idm PATH, --writer PATH, --results FILE, --build DIR,
#            --clean (start over: removes OUT, only if this script wrote it),
#            --perturb-models a,b,... (robustness step; full: all, every model of Table 1;
#            quick: stableidm; "none" skips the step), --perturb-kinds a,b,... (full: every kind
#            of docs/PERTURB.md; quick: flicker,warp,frame_drop), --perturb-severities "s1 s2 ..."
#            (full: 0.33 0.67 1; quick: 1), --replay-perturbed N (the N most harmful kinds'
#            perturbed videos replayed; full 2, quick 1, 0 = none)
#
# Every step resumes: a killed run continues where it stopped when started again with the same
# arguments (idm synth/train/eval resume; geomerr/smooth/figures are skipped once their output exists).
set -euo pipefail
cd "$(dirname "$0")/.."
ARGS="$*"

QUICK=0
CLEAN=0
SEED_MODELS_SET=0
OUT=""
STEPS=""
IMAGE=""
SEEDS=""
SEED_MODELS="stableidm,resnet"
IDM=""
WRITER=""
RESULTS=""
BUILD=${BUILD_DIR:-build}
PERTURB_MODELS=""
PERTURB_KINDS=""
PERTURB_SEVERITIES=""
while [[ $# -gt 0 ]]; do
  case "$1" in
    --quick) QUICK=1 ;;
    --clean) CLEAN=1 ;;
    --out) OUT=$2; shift ;;
    --steps) STEPS=$2; shift ;;
    --image-size) IMAGE=$2; shift ;;
    --seeds) SEEDS=$2; shift ;;
    --seed-models) SEED_MODELS=$2; SEED_MODELS_SET=1; shift ;;
    --idm) IDM=$2; shift ;;
    --writer) WRITER=$2; shift ;;
    --results) RESULTS=$2; shift ;;
    --build) BUILD=$2; shift ;;
    --perturb-models) PERTURB_MODELS=$2; shift ;;
    --perturb-kinds) PERTURB_KINDS=$2; shift ;;
    --perturb-severities) PERTURB_SEVERITIES=$2; shift ;;
    --replay-perturbed) REPLAY_PERTURBED=$2; shift ;;
    -h|--help) sed -n 2,45p "$0"; exit 0 ;;
    *) echo "reproduce_tables.sh: unknown argument '$1' (see --help)" >&2; exit 2 ;;
  esac
  shift
done

if [[ $QUICK == 1 ]]; then
  MODE=quick
  OUT=${OUT:-out/reproduce-quick}
  EPOCHS=${EPOCHS:-1}
  PT_EPOCHS=1
  PT=(--size 32x32 --channels 16 --threads 1 --workers 1)
  SEEDS=${SEEDS:-2}
  [[ $SEED_MODELS_SET == 1 ]] || SEED_MODELS=stableidm
  RESULTS=${RESULTS:-$OUT/RESULTS.md}
  SYNTH=(--episodes 8 --tasks 2 --size 64x64 --eval-fraction 0.25 --corrupt-fraction 0.5)
  PRESET=tiny
  TRAIN=(--preset tiny --batch-size 2 --warmup 2 --checkpoint-every 1000 --log-every 4 --workers 1
         --threads 1 --device cpu)
  EVAL=(--workers 1 --threads 1 --device cpu)
  # 2 cm voxels: the swept-volume IoU of a smoke test (2.5x faster than the default 1 cm).
  GEOMERR=(--hausdorff-every 0 --voxel 0.02)
  PERTURB_MODELS=${PERTURB_MODELS:-stableidm}
  PERTURB_KINDS=${PERTURB_KINDS:-flicker,warp,frame_drop}
  PERTURB_SEVERITIES=${PERTURB_SEVERITIES:-1}
else
  MODE=full
  OUT=${OUT:-out/reproduce-full}
  # 64x64 input (the cpu preset's layout at 4/9 of its 96x96 pixels) and 400 steps: what fits in
  # 90 minutes on the 2-core machine with other work on it (docs/RESULTS.md gives the time).
  # 64x64 input: the encoder idm pretrain writes, and every model's head trained for the same
  # number of epochs from its cached features (docs/RESULTS.md gives the time).
  # 300 episodes, pretrain 3 and heads 5 epochs: on a tuning dataset (seed 5, never this one)
  # going from 100 to 300 episodes took the StableIDM head's validation loss from 0.206 to 0.080
  # and the encoder's validation mIoU from 0.37 to 0.63 (docs/RESULTS.md), and this fits the
  # 90-minute budget on 2 cores (AnyPos's head is the slow one).
  EPOCHS=${EPOCHS:-5}
  PT_EPOCHS=3
  IMAGE=${IMAGE:-64}
  PT=(--size "${IMAGE}x${IMAGE}")
  SEEDS=${SEEDS:-3}
  RESULTS=${RESULTS:-docs/RESULTS.md}
  SYNTH=(--episodes 300)
  PRESET=cpu
  TRAIN=(--preset cpu --batch-size 8 --warmup 50 --checkpoint-every 500 --log-every 10)
  EVAL=()
  GEOMERR=(--hausdorff-every 0)  # RESULTS.md reports EE errors and swept IoU, not Hausdorff
  # Every model of Table 1 (resolved below from the registry): 22 perturbed datasets x 8 evals,
  # about 70 min on the idle 2-core machine (AnyPos's eval alone is 90 s; docs/RESULTS.md).
  PERTURB_MODELS=${PERTURB_MODELS:-all}
  PERTURB_SEVERITIES=${PERTURB_SEVERITIES:-0.33 0.67 1}
fi
REPLAY_PERTURBED=${REPLAY_PERTURBED:-$([[ $MODE == quick ]] && echo 1 || echo 2)}
if ! [[ $REPLAY_PERTURBED =~ ^[0-9]+$ ]]; then echo "--replay-perturbed: expected a count, got '$REPLAY_PERTURBED'" >&2; exit 2; fi
if [[ -n $STEPS ]] && ! [[ $STEPS =~ ^[1-9][0-9]*$ ]]; then echo "--steps: expected a positive integer, got '$STEPS'" >&2; exit 2; fi
# The budget: --steps N when given, else EPOCHS passes over the training windows (window stride 4:
# every frame is still supervised at each of the K window positions).
if [[ -n $STEPS ]]; then BUDGET=(--steps "$STEPS"); else BUDGET=(--epochs "$EPOCHS"); fi
if [[ -n $IMAGE ]] && ! [[ $IMAGE =~ ^[1-9][0-9]*$ ]]; then echo "--image-size: expected a positive integer, got '$IMAGE'" >&2; exit 2; fi
if ! [[ $SEEDS =~ ^[1-9][0-9]*$ ]]; then echo "--seeds: expected a positive integer, got '$SEEDS'" >&2; exit 2; fi

if [[ -z $IDM || -z $WRITER ]]; then
  if [[ ! -f $BUILD/CMakeCache.txt ]]; then
    cmake -S . -B "$BUILD" -G Ninja -DCMAKE_BUILD_TYPE=Release >/dev/null
  fi
  cmake --build "$BUILD" --target idm reproduce_results -j "$(nproc)"
  IDM=${IDM:-$BUILD/bin/idm}
  WRITER=${WRITER:-$BUILD/bin/reproduce_results}
fi
# Table 1's methods, in its order, from the model registry (libidm/models/model_registry.h).
mapfile -t MODELS < <("$IDM" models --table1)
((${#MODELS[@]})) || { echo "reproduce_tables.sh: '$IDM models --table1' listed no models" >&2; exit 1; }
if [[ $PERTURB_MODELS == all ]]; then PERTURB_MODELS=$(IFS=,; echo "${MODELS[*]}"); fi
if [[ $CLEAN == 1 && -d $OUT ]]; then
  if [[ ! -f $OUT/.reproduce_tables ]]; then
    echo "--clean: $OUT was not written by reproduce_tables.sh (no .reproduce_tables marker); not removing it" >&2
    exit 2
  fi
  rm -rf "$OUT"
fi
mkdir -p "$OUT"
touch "$OUT/.reproduce_tables"
DATA=$OUT/data
TIMES=$OUT/timings.tsv
log() { echo "[reproduce $(date -u +%H:%M:%S)] $*"; }
# Runs a step and appends its wall time to timings.tsv (step, label, seconds).
timed() {
  local step=$1 label=$2; shift 2
  local t0; t0=$(date +%s%N)
  "$@"
  local ms=$((($(date +%s%N) - t0) / 1000000))
  printf '%s\t%s\t%d.%03d\n' "$step" "$label" $((ms / 1000)) $((ms % 1000)) >>"$TIMES"
}
T_START=$(date +%s)

log "mode $MODE: out $OUT, ${BUDGET[*]}, seeds 0..$((SEEDS - 1)) for $SEED_MODELS, seed 0 for the others"
timed synth data "$IDM" synth --out "$DATA" --seed 0 "${SYNTH[@]}"

# The shared frozen encoder: arm-part segmentation of the train split's link-ID masks (never the
# joint labels); every model trains its head from cached features of it (docs/MODELS.md).
ENC=$OUT/encoder/encoder.pt
if [[ ! -f $ENC.json ]]; then
  log "pretrain encoder ($PT_EPOCHS epochs)"
  mkdir -p "$OUT/encoder"
  pt_resume=(); [[ -d $ENC.work ]] && pt_resume=(--resume)
  timed pretrain encoder "$IDM" pretrain --data "$DATA" --out "$ENC" --epochs "$PT_EPOCHS" \
    "${PT[@]}" "${pt_resume[@]}"
fi
STRIDE=$OUT/configs/train_options.json
mkdir -p "$OUT/configs"
echo '{"window_stride": 4}' >"$STRIDE"

# The constant reference predictor (no training; the mean training pose for every frame): the
# floor row of Tables 1 and 2 and of the 3D errors, and Table 1's "x constant" ratios.
REF=$OUT/reference/constant
for masks in masks masks_corrupted; do
  if [[ -f $REF/eval-$masks/metrics.json ]]; then continue; fi
  log "eval reference constant with $masks"
  timed eval "reference/constant/$masks" "$IDM" eval --reference constant --data "$DATA" \
    --out "$REF/eval-$masks" --masks "$masks" "${EVAL[@]}"
done
if [[ ! -f $REF/geomerr/summary.json ]]; then
  log "geomerr reference constant"
  timed geomerr reference/constant "$IDM" geomerr --data "$DATA" \
    --pred "$REF/eval-masks/predictions.h5" --out "$REF/geomerr" "${GEOMERR[@]}"
fi

NEAR=$OUT/reference/nearest
if [[ ! -f $NEAR/eval-masks/metrics.json ]]; then
  log "eval reference nearest (encoder features)"
  timed eval reference/nearest/masks "$IDM" eval --reference nearest --encoder "$ENC" \
    --data "$DATA" --out "$NEAR/eval-masks" "${EVAL[@]}"
fi
has_seeds() { [[ ",$SEED_MODELS," == *",$1,"* ]]; }
RUNS=()
for seed in $(seq 0 $((SEEDS - 1))); do
  for m in "${MODELS[@]}"; do
    if [[ $seed -gt 0 ]] && ! has_seeds "$m"; then continue; fi
    RUNS+=("seed-$seed/$m")
  done
done

for r in "${RUNS[@]}"; do
  seed=${r%%/*}; seed=${seed#seed-}; m=${r#*/}
  dir=$OUT/runs/$r
  if [[ -f $dir/train/COMPLETE ]]; then log "train $r: complete"; else
    log "train $r (${BUDGET[*]})"
    resume=(); [[ -d $dir/train ]] && resume=(--resume)
    mkdir -p "$dir"
    model=$m
    if [[ -n $IMAGE ]]; then
      # The preset's config at another input size (docs/MODELS.md: a model config JSON).
      model=$OUT/configs/$m.json
      mkdir -p "$OUT/configs"
      printf '{"model": "%s", "preset": "%s", "image_height": %d, "image_width": %d}\n' \
        "$m" "$PRESET" "$IMAGE" "$IMAGE" >"$model"
    fi
    timed train "$r" "$IDM" train --data "$DATA" --model "$model" --out "$dir/train" "${BUDGET[@]}" \
      --encoder "$ENC" --options "$STRIDE" --seed "$seed" "${TRAIN[@]}" "${resume[@]}"
  fi
  for masks in masks masks_corrupted; do
    ev=$dir/eval-$masks
    if [[ -f $ev/metrics.json ]]; then continue; fi
    log "eval $r with $masks"
    timed eval "$r/$masks" "$IDM" eval --run "$dir/train" --data "$DATA" --out "$ev" --masks "$masks" \
      "${EVAL[@]}"
  done
  if [[ ! -f $dir/geomerr/summary.json ]]; then
    log "geomerr $r"
    timed geomerr "$r" "$IDM" geomerr --data "$DATA" --pred "$dir/eval-masks/predictions.h5" \
      --out "$dir/geomerr" "${GEOMERR[@]}"
  fi
  if [[ ! -f $dir/smooth/summary.json ]]; then
    log "smooth $r"
    timed smooth "$r" "$IDM" smooth --pred "$dir/eval-masks/predictions.h5" --out "$dir/smooth"
  fi
done

FIG=$OUT/figures
if [[ ! -f $FIG/index.json ]]; then
  evals=()
  for m in "${MODELS[@]}"; do evals+=("$OUT/runs/seed-0/$m/eval-masks"); done
  log "figures"
  timed figures all "$IDM" figures --eval "${evals[@]}" --data "$DATA" --out "$FIG" --formats png
fi
if [[ ! -f $FIG/loss_curves.png ]]; then
  runs=()
  for m in "${MODELS[@]}"; do runs+=("$OUT/runs/seed-0/$m/train"); done
  log "loss curves"
  timed figures curves "$IDM" curves --run "${runs[@]}" --out "$FIG" --formats png
fi

# Robustness to generated-video artifacts (docs/PERTURB.md): the eval split perturbed per kind and
# severity (idm perturb resumes per episode), each seed-0 run of --perturb-models evaluated on it
# (skipped once its metrics.json exists). ROBUST/evals/<kind>-s<sev>/<model>/ and ROBUST/evals/s0/
# (severity 0: decoded and re-encoded only) are what reproduce_results reads; the constant
# reference's row is OUT/reference/constant's eval (it does not look at the frames).
ROBUST=$OUT/robustness
if [[ $PERTURB_MODELS != none ]]; then
  # Every kind of datasets/perturb/perturb.h (PerturbKindNames; idm perturb rejects others).
  PERTURB_KINDS=${PERTURB_KINDS:-flicker,motion_blur,defocus,frame_drop,jpeg,warp,ghost}
  IFS=, read -r -a P_MODELS <<<"$PERTURB_MODELS"
  IFS=, read -r -a P_KINDS <<<"$PERTURB_KINDS"
  read -r -a P_SEVS <<<"$PERTURB_SEVERITIES"
  ((${#P_KINDS[@]})) || { echo "reproduce_tables.sh: no perturbation kinds" >&2; exit 1; }
  P_POINTS=("s0:${P_KINDS[0]}:0")
  for k in "${P_KINDS[@]}"; do
    for s in "${P_SEVS[@]}"; do P_POINTS+=("$k-s$s:$k:$s"); done
  done
  for point in "${P_POINTS[@]}"; do
    name=${point%%:*}; rest=${point#*:}; kind=${rest%%:*}; sev=${rest#*:}
    pdata=$ROBUST/data/$name
    if ! grep -qs '"episodes"' "$pdata/perturb.json"; then  # written last by idm perturb
      log "perturb $kind at severity $sev"
      timed perturb "$name" "$IDM" perturb --data "$DATA" --kind "$kind" --severity "$sev" \
        --out "$pdata" --seed 0 --split eval
    fi
    for m in "${P_MODELS[@]}"; do
      ev=$ROBUST/evals/$name/$m
      if [[ -f $ev/metrics.json ]]; then continue; fi
      log "eval seed-0/$m on $name"
      timed eval "robustness/$name/$m" "$IDM" eval --run "$OUT/runs/seed-0/$m/train" --data "$pdata" \
        --out "$ev" --masks masks "${EVAL[@]}"
    done
  done
fi

# Task success in open-loop replay (docs/REPLAY.md): the ground-truth trajectories (the control),
# the constant reference's predictions (the floor) and every run's eval predictions replayed in
# MuJoCo (idm replay resumes per episode; a finished folder is skipped once its summary.json
# exists). Then the perturbed videos: the --replay-perturbed kinds that hurt most (the largest
# distance at their largest severity over s = 0, reproduce_results --print-worst-kinds), each
# robustness eval of --perturb-models on them replayed. REPLAY/ground_truth/,
# REPLAY/reference/constant/, REPLAY/seed-N/<model>/ and REPLAY/perturbed/<point>/<model>/ are
# what reproduce_results reads; env REPLAY_STEP=none skips the step.
REPLAY=$OUT/replay
if [[ ${REPLAY_STEP:-on} != none ]]; then
  if [[ ! -f $REPLAY/ground_truth/summary.json ]]; then
    log "replay ground truth"
    timed replay ground_truth "$IDM" replay --data "$DATA" --ground-truth --out "$REPLAY/ground_truth"
  fi
  if [[ ! -f $REPLAY/reference/constant/summary.json ]]; then
    log "replay reference constant"
    timed replay reference/constant "$IDM" replay --data "$DATA" --run "$OUT/reference/constant/eval-masks" \
      --out "$REPLAY/reference/constant"
  fi
  for r in "${RUNS[@]}"; do
    if [[ -f $REPLAY/$r/summary.json ]]; then continue; fi
    log "replay $r"
    timed replay "$r" "$IDM" replay --data "$DATA" --run "$OUT/runs/$r/eval-masks" --out "$REPLAY/$r"
  done
  if [[ $PERTURB_MODELS != none && $REPLAY_PERTURBED -gt 0 ]]; then
    mapfile -t WORST < <("$WRITER" --root "$OUT" --print-worst-kinds "$REPLAY_PERTURBED")
    for point in "${WORST[@]}"; do
      for m in "${P_MODELS[@]}"; do
        dst=$REPLAY/perturbed/$point/$m
        if [[ -f $dst/summary.json ]]; then continue; fi
        log "replay seed-0/$m on $point"
        timed replay "perturbed/$point/$m" "$IDM" replay --data "$ROBUST/data/$point" \
          --run "$ROBUST/evals/$point/$m" --out "$dst"
      done
    done
  fi
fi

T_END=$(date +%s)
FIGDIR=""
NOTES=""
if [[ $MODE == full ]]; then
  # The hand-written discussion of the full run's numbers (kept in the repo, appended verbatim).
  [[ -f docs/results_discussion.md ]] && NOTES=docs/results_discussion.md
  # The figures RESULTS.md shows, next to it (docs/results/).
  FIGDIR=$(dirname "$RESULTS")/results
  mkdir -p "$FIGDIR"
  # All figures except the per-model galleries of the baselines and ablations (about 0.45 MB each;
  # they stay in OUT/figures and RESULTS.md names them there).
  for f in "$FIG"/*.png; do
    case $(basename "$f") in gallery_heavy_*) [[ $(basename "$f") == gallery_heavy_stableidm.png ]] || continue ;; esac
    cp "$f" "$FIGDIR"/
  done
fi
log "writing $RESULTS"
"$WRITER" --root "$OUT" --mode "$MODE" --steps "${STEPS:-0}" --epochs "${EPOCHS:-0}" --wall-s $((T_END - T_START)) \
  --out "$RESULTS" ${FIGDIR:+--figures "$FIGDIR"} \
  ${NOTES:+--notes "$NOTES"} --command "bench/reproduce_tables.sh${ARGS:+ $ARGS}"
log "done in $((T_END - T_START)) s: $RESULTS"
