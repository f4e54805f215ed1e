#!/usr/bin/env bash
# Usage: bench_localization.sh BUILD MODE OUTDIR
#   smoke: 1k and 10k node maps, briefly (< 60 s); full: adds 100k (and 1M
#   with BENCH_LOC_FULL=1m in the environment).
set -euo pipefail
build=$1
mode=$2
out=$3
mkdir -p "$out"
bin="$build/bin/bench_localization"
if [[ "$mode" == "smoke" ]]; then
  "$bin" --benchmark_min_time=0.05 --benchmark_out="$out/bench_localization.json" --benchmark_out_format=json
else
  BENCH_LOC_FULL=${BENCH_LOC_FULL:-1} "$bin" --benchmark_min_time=0.5 \
    --benchmark_out="$out/bench_localization.json" --benchmark_out_format=json
fi
