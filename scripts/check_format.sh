#!/usr/bin/env bash
# Fails when a C++ file differs from .clang-format (run with --fix to rewrite them in place).
set -euo pipefail
cd "$(dirname "$0")/.."
if ! command -v clang-format >/dev/null; then
  echo "check_format: clang-format not installed, skipped"; exit 0
fi
mapfile -t files < <(git ls-files '*.h' '*.cpp' 2>/dev/null)
if [[ "${1:-}" == "--fix" ]]; then clang-format -i "${files[@]}"; exit 0; fi
bad=0
for f in "${files[@]}"; do
  if ! clang-format --dry-run -Werror "$f" >/dev/null 2>&1; then echo "needs formatting: $f"; bad=1; fi
done
if ((bad)); then echo "check_format: run scripts/check_format.sh --fix"; exit 1; fi
echo "check_format: ${#files[@]} files ok"
