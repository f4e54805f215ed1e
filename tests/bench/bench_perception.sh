#!/usr/bin/env bash
# Robot-side perception per frame (docs/PERCEPTION.md). Usage: bench_perception.sh BUILD full|smoke OUTDIR
set -euo pipefail
build=${1:?build dir}
mode=${2:-full}
out=${3:-$build/bench-results}
mkdir -p "$out"
bin="$build/bin/bench_perception"
[[ -x "$bin" ]] || { echo "bench_perception not built: cmake --build $build --target bench_perception" >&2; exit 1; }
if [[ "$mode" == smoke ]]; then
  min_time=0.05
else
  min_time=2
fi
echo "cpu: $(grep -m1 'model name' /proc/cpuinfo | cut -d: -f2- | sed 's/^ //'), $(nproc) cores"
"$bin" --benchmark_min_time="$min_time" --benchmark_out="$out/bench_perception.json" --benchmark_out_format=json
