#!/usr/bin/env bash
# The real-frame check's figures (docs/FORMATS.md "Real-frame check"): the real AgiBot G1 (URDF from
# ../shared/robots) posed by IK from the end-effector poses of the Genie-Envisioner sample and drawn
# over that sample's real frames through their own calibration, with `idm robot render --background`.
#
#   scripts/real_frame_figure.sh [IDM] [OUT_DIR]     (defaults: build/bin/idm, docs/results)
#
# Writes real_frame_g1.png (head frame 0, grippers on their real 0.084 m adapter),
# real_frame_g1_urdf.png (the same with the grippers where the URDF puts them) and
# real_frame_g1_hand_right.png (the right hand camera's frame 0). Exits 0 with a note when
# ../shared is absent.
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
idm=${1:-$root/build/bin/idm}
out=${2:-$root/docs/results}
shared=$root/../shared
sample=$shared/agibot_samples/Genie-Envisioner/gesim_video_gen_examples/sample_0
urdf=$shared/robots/agibot_g1/agibot_g1/agibot_g1.urdf
if [[ ! -f $urdf || ! -f $sample/head_color/0.png ]]; then
  echo "real_frame_figure: $shared not found (the G1 URDF and the Genie-Envisioner sample); nothing done"
  exit 0
fi
mkdir -p "$out"
common=(robot render --robot "$urdf" --allow-missing-meshes --camera "$sample" --frame 0
  --ee-poses "$sample/actions.npy" --color-by-link --alpha 0.45 --outline 1)
"$idm" "${common[@]}" --background "$sample/head_color/0.png" --gripper-mount-offset 0.084 \
  --out "$out/real_frame_g1.png"
"$idm" "${common[@]}" --background "$sample/head_color/0.png" --out "$out/real_frame_g1_urdf.png"
"$idm" "${common[@]}" --background "$sample/hand_right_color/0.png" --camera-name hand_right \
  --gripper-mount-offset 0.084 --out "$out/real_frame_g1_hand_right.png"
