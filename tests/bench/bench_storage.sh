#!/usr/bin/env bash
# Storage benchmark (docs/STORAGE.md). Usage: bench_storage.sh BUILD MODE OUTDIR
#   MODE smoke: each measurement briefly (< 1 min) and the process-crash test
#   at 5 iterations (each mode: WAL and redo log); full: the reported numbers, plus the process-crash test at
#   1000 iterations (OLTSM_CRASH_ITERATIONS; `make test` runs it at 50).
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
crash_iterations=1000
[[ "$mode" == smoke ]] && crash_iterations=5
echo "== process crash test, $crash_iterations iterations" | tee -a "$report"
start=$(date +%s)
OLTSM_CRASH_ITERATIONS=$crash_iterations "$build/bin/oltsm_storage_tests" \
  --gtest_filter='*CrashTest.*' --gtest_brief=1 \
  --gtest_output="xml:$out/crash_test.xml" | tee -a "$report"
echo "crash_iterations: $crash_iterations" | tee -a "$report"
# Both modes (Store/CrashTest.*/Wal and /RedoLog): their batches summed.
echo "crash_acknowledged_batches: $(grep -oE 'acknowledged_batches"?( value)?="[0-9]+' "$out/crash_test.xml" | grep -oE '[0-9]+$' | awk '{s += $1} END {print s}')" \
  | tee -a "$report"
echo "crash_seconds: $(( $(date +%s) - start ))" | tee -a "$report"
rm -rf "$dir"
