#!/usr/bin/env bash
# Usage: bench_localization.sh BUILD MODE OUTDIR
#   smoke: 1k and 10k node maps, briefly (< 60 s; 8 of the 64 fixed queries);
#   full (`make bench`): adds 100k, all 64 fixed queries. The 1M-node map is
#   not in `make bench` (its build alone takes many minutes): run
#   `BENCH_LOC_FULL=1m bash tests/bench/bench_localization.sh BUILD full OUT`.
set -euo pipefail
build=$1
mode=$2
out=$3
mkdir -p "$out"
bin="$build/bin/bench_localization"
if [[ "$mode" == "smoke" ]]; then
  BENCH_LOC_QUERIES=${BENCH_LOC_QUERIES:-8} "$bin" --benchmark_min_time=0.05 \
    --benchmark_out="$out/bench_localization.json" --benchmark_out_format=json
else
  BENCH_LOC_FULL=${BENCH_LOC_FULL:-1} "$bin" --benchmark_min_time=0.5 \
    --benchmark_out="$out/bench_localization.json" --benchmark_out_format=json
fi
