#!/usr/bin/env bash
# What a frame request costs the I/O threads before the map sees it (docs/PERFORMANCE.md). Usage: bench_api.sh BUILD full|smoke OUTDIR
set -euo pipefail
build=${1:?build dir}
mode=${2:-full}
out=${3:-$build/bench-results}
mkdir -p "$out"
bin="$build/bin/bench_api"
[[ -x "$bin" ]] || { echo "bench_api not built: cmake --build $build --target bench_api" >&2; exit 1; }
if [[ "$mode" == smoke ]]; then
  min_time=0.05
else
  min_time=2
fi
"$bin" --benchmark_min_time="$min_time" --benchmark_out="$out/bench_api.json" --benchmark_out_format=json
