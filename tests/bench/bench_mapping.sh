#!/usr/bin/env bash
# Per-frame mapping cost (docs/MAPPING.md). Usage: bench_mapping.sh BUILD full|smoke OUTDIR
set -euo pipefail
build=${1:?build dir}
mode=${2:-full}
out=${3:-$build/bench-results}
mkdir -p "$out"
bin="$build/bin/bench_mapping"
[[ -x "$bin" ]] || { echo "bench_mapping not built: cmake --build $build --target bench_mapping" >&2; exit 1; }
if [[ "$mode" == smoke ]]; then
  min_time=0.05
else
  min_time=2
fi
"$bin" --benchmark_min_time="$min_time" --benchmark_out="$out/bench_mapping.json" --benchmark_out_format=json
