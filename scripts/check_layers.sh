#!/usr/bin/env bash
# Checks the layering of docs/ARCHITECTURE.md "Layers": every #include "<lib>/..." of a library's
# sources names the library itself or one it may include. Prints each violation as
# FILE:LINE: <lib> may not include <header> (allowed: ...) and exits 1; exit 0 when clean.
#   scripts/check_layers.sh [ROOT]      (ROOT: the source tree, default: this script's tree)
set -euo pipefail
ROOT=${1:-"$(cd "$(dirname "$0")/.." && pwd)"}
cd "$ROOT"

# library folder -> the include prefixes it may use besides its own (space-separated).
declare -A ALLOWED=(
  [common]=""
  [geometry]="common"
  [viz]="common geometry"
  [datasets/parquet]="common"
  [datasets/formats]="common geometry datasets/parquet"
  [datasets/synth]="common geometry viz datasets/formats"
  [datasets/training]="common geometry datasets/formats"
  [datasets/perturb]="common geometry datasets/formats datasets/synth"
  [diagnostics]="common geometry viz datasets/formats"
  [sim]="common geometry datasets/formats"
)
# Torch-free libraries inside libidm/: files -> allowed prefixes.
declare -A FILE_ALLOWED=(
  [libidm/models/model_config]="common geometry libidm/models/model_registry libidm/models/model_config"
  [libidm/models/model_registry]="common geometry libidm/models/model_config libidm/models/model_registry"
)

prefix_of() {  # the library prefix of an include path: datasets/x/... -> datasets/x
  case "$1" in
    datasets/*) echo "$1" | cut -d/ -f1-2 ;;
    *) echo "$1" | cut -d/ -f1 ;;
  esac
}

bad=0
check_file() {  # file, own prefix, allowed prefixes
  local file=$1 own=$2 allowed=$3 line inc p ok
  while IFS=: read -r line inc; do
    inc=${inc#*\"}
    inc=${inc%%\"*}
    p=$(prefix_of "$inc")
    [[ $p == "$own" ]] && continue
    ok=0
    for a in $allowed; do
      if [[ $p == "$a" || $inc == "$a".h ]]; then ok=1; fi
    done
    if ((!ok)); then
      echo "$file:$line: $own may not include $inc (allowed: ${allowed:-nothing else})"
      bad=1
    fi
  done < <(grep -nE '^#include "(common|geometry|viz|datasets|diagnostics|libidm|apps)/' "$file")
}

for lib in "${!ALLOWED[@]}"; do
  [[ -d $lib ]] || continue
  while IFS= read -r -d '' f; do
    check_file "$f" "$lib" "${ALLOWED[$lib]}"
  done < <(find "$lib" -maxdepth 2 \( -name '*.h' -o -name '*.cpp' \) -print0)
done
for stem in "${!FILE_ALLOWED[@]}"; do
  for f in "$stem".h "$stem".cpp; do
    [[ -f $f ]] && check_file "$f" "$stem" "${FILE_ALLOWED[$stem]}"
  done
done
# No torch header outside libidm/ (the CLI, notebooks' torch-free parts and every library below).
while IFS=: read -r f line _; do
  echo "$f:$line: torch header outside libidm/"
  bad=1
done < <(grep -rnE '^#include <(torch|ATen|c10)/' common geometry viz datasets diagnostics sim apps \
           2>/dev/null || true)
if ((bad)); then exit 1; fi
echo "layers: clean (${#ALLOWED[@]} libraries, ${#FILE_ALLOWED[@]} torch-free libidm parts)"
