#!/usr/bin/env bash
# `make eval`: regenerates every table and plot of docs/EVALUATION.md.
#   usage: tests/eval/run.sh BUILD_DIR
# Generates the hallway and the hospital (seed 7) under BUILD/eval-data,
# imports TUM fr2/desk and Argoverse 2 from ../shared/data (skipped with a
# message when absent), runs `oltsm eval` on each (in process), measures the
# grid PNG sizes, and writes the tables between the markers of
# docs/EVALUATION.md; the PR curves go to docs/eval/<dataset>.pr.svg.
set -euo pipefail
build=${1:-build}
root=$(cd "$(dirname "$0")/../.." && pwd)
oltsm="$build/bin/oltsm"
data="$build/eval-data"
out="$build/eval"
shared="$root/../shared/data"
mkdir -p "$data" "$out" "$root/docs/eval"
[[ -x "$oltsm" ]] || { echo "no $oltsm: build first" >&2; exit 2; }
seed=7

run_eval() {  # name dataset_dir base queries
  local name=$1 dir=$2 base=$3 queries=$4
  echo "== oltsm eval --dataset $dir --base $base --queries $queries --out $out/$name.json"
  local t0=$SECONDS
  "$oltsm" eval --dataset "$dir" --base "$base" --queries "$queries" --out "$out/$name.json" --svg "$root/docs/eval/$name.pr.svg"
  echo "   ($((SECONDS - t0)) s)"
  python3 "$root/tests/eval/grid_png.py" "$dir/world.json" "$out/$name.json"
}

echo "== generating hallway and hospital (seed $seed)"
"$oltsm" dataset generate --world hallway --seed $seed --out "$data/hallway" >/dev/null
"$oltsm" dataset generate --world hospital --seed $seed --out "$data/hospital" >/dev/null

run_eval hallway "$data/hallway" LH0 LH1,LH2,LH3,LH4
run_eval hospital "$data/hospital" H0 H1,H2,H3,H4

if [[ -d "$shared/tum_fr2_desk_goreloc" ]]; then
  "$oltsm" dataset import tum-fr2-desk --from "$shared/tum_fr2_desk_goreloc" --out "$data/tum" >/dev/null
  run_eval tum "$data/tum" map query
else
  echo "skipping TUM: $shared/tum_fr2_desk_goreloc is absent"
fi
if [[ -d "$shared/av2_sensor_logs" ]]; then
  "$oltsm" dataset import av2 --from "$shared/av2_sensor_logs" --out "$data/av2" >/dev/null
  for base in $(python3 -c "import json,sys; print(' '.join(s['name'] for s in json.load(open(sys.argv[1]))['sessions'] if s['name'].endswith('_map')))" "$data/av2/world.json"); do
    log=${base%_map}
    run_eval "av2-$log" "$data/av2" "$base" "${log}_query"
  done
else
  echo "skipping Argoverse 2: $shared/av2_sensor_logs is absent"
fi

python3 "$root/tests/eval/tables.py" "$out" "$root/docs/EVALUATION.md"
echo "== tables written into docs/EVALUATION.md; plots in docs/eval/"
