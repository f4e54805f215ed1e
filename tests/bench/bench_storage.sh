#!/usr/bin/env bash
# Storage benchmark (docs/STORAGE.md). Usage: bench_storage.sh BUILD MODE OUTDIR
#   MODE smoke: each measurement briefly (< 30 s); full: the reported numbers,
#   plus the process-crash test at 1000 iterations.
# Files go under ./var of the repository root (the real disk, never tmpfs).
set -euo pipefail
build=${1:-build}
mode=${2:-full}
out=${3:-$build/bench-results}
root=$(cd "$(dirname "$0")/../.." && pwd)
build=$(cd "$build" && pwd)
mkdir -p "$out"
out=$(cd "$out" && pwd)
cd "$root"
dir=var/bench-storage
mkdir -p "$dir"
report="$out/bench_storage.txt"
{
  echo "filesystem: $(stat -f -c %T "$dir") ($(df -P "$dir" | awk 'NR==2 {print $1}'))"
  echo "cpus: $(nproc)"
  if [[ "$mode" == smoke ]]; then
    "$build/bin/bench_storage" --dir "$dir" --smoke
  else
    "$build/bin/bench_storage" --dir "$dir"
  fi
} | tee "$report"
if [[ "$mode" == full ]]; then
  echo "== process crash test, 1000 iterations"
  OLTSM_CRASH_ITERATIONS=1000 "$build/bin/oltsm_storage_tests" \
    --gtest_filter='CrashTest.*' --gtest_brief=1 | tee -a "$report"
fi
rm -rf "$dir"
