#!/usr/bin/env bash
# Runs every benchmark. Usage: run.sh BUILD_DIR full|smoke
# smoke: each once, briefly (CI keeps them from rotting); full: the numbers
# reported in docs/PERFORMANCE.md.
set -euo pipefail
build=${1:-build}
mode=${2:-full}
here=$(cd "$(dirname "$0")" && pwd)
out="$build/bench-results"
mkdir -p "$out"
status=0
for script in "$here"/bench_*.sh; do
  [[ -e "$script" ]] || continue
  name=$(basename "$script" .sh)
  echo "== $name ($mode)"
  if ! bash "$script" "$build" "$mode" "$out"; then
    echo "!! $name failed"
    status=1
  fi
done
exit $status
