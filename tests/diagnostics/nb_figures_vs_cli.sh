#!/usr/bin/env bash
# `idm figures` on the evals and dataset of nb_figures (run first: CTest fixture nb_figures_out)
# writes the same .dat bytes as the notebook's builders wrote into OUT/figures.
# Usage: nb_figures_vs_cli.sh IDM_EXE NB_FIGURES_OUT
set -euo pipefail
idm=$1 out=$2
rm -rf "$out/cli"
"$idm" figures --eval "$out/eval-tiny/stableidm" "$out/eval-tiny/stableidm-no-dfa" \
  --data "$out/data-tiny" --gallery 4 --formats png --out "$out/cli"
n=0
for f in "$out"/cli/*.dat; do
  cmp "$f" "$out/figures/$(basename "$f")"
  n=$((n + 1))
done
echo "nb_figures_vs_cli: $n .dat files identical"
((n >= 6))
