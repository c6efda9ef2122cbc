#!/usr/bin/env bash
# CTest reproduce_tables_quick: bench/reproduce_tables.sh --quick end to end (tiny data, tiny
# models: the pipeline, not the numbers), then checks that RESULTS.md holds every section the
# steps feed, each with its floor row. Usage: reproduce_quick_test.sh OUT IDM WRITER
set -euo pipefail
OUT=$1 IDM=$2 WRITER=$3
bash "$(dirname "$0")/reproduce_tables.sh" --quick --clean --out "$OUT" --idm "$IDM" --writer "$WRITER"
R=$OUT/RESULTS.md
fail=0
expect() {  # expect "what" PATTERN: a line of RESULTS.md matches the extended regex PATTERN
  if ! grep -Eq -- "$2" "$R"; then echo "FAIL: $R has no $1 (/$2/)" >&2; fail=1; fi
}
expect "Table 1" '^## Table 1'
expect "Table 1 constant row" '^\| \*Constant \(mean training pose\)\* \| [0-9]'
expect "Table 2" '^## Table 2'
expect "DFA weights section" '^## DFA weights'
expect "robustness section" '^## Robustness to generated-video artifacts'
expect "robustness constant row" '^\| \*Constant \(mean training pose\)\* \| [0-9.]+ / [0-9.]+ \|'
expect "replay section" '^## Task success in open-loop replay'
expect "replay control row" '^\| \*ground truth \(control\)\* \| [0-9.]+ \|'
expect "replay floor row" '^\| \*constant \(floor: the mean training pose\)\* \| [0-9.]+ \|'
expect "replay StableIDM row" '^\| \*\*StableIDM\*\* \([0-9]+ seeds\) \| [0-9.]+'
expect "perturbed-video replay table" '^\*\*Replay of the perturbed videos'
expect "perturbed-video replay row" '^\| \*\*StableIDM\*\* \| [0-9.]+ / .* \| [0-9.]+ / '
exit $fail
