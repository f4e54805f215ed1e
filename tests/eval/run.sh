#!/usr/bin/env bash
# `make eval`: regenerates every table and plot of docs/EVALUATION.md.
#   usage: tests/eval/run.sh BUILD_DIR
# Generates the hallway and the hospital (seed 7) under BUILD/eval-data,
# imports TUM fr2/desk and Argoverse 2 from ../shared/data (skipped with a
# message when absent), runs `oltsm eval` on each (in process), measures the
# grid PNG sizes, and writes the tables between the markers of
# docs/EVALUATION.md; the PR curves go to docs/eval/<dataset>.pr.svg.
#
# Speed (nothing measured changes): the evaluations run in EVAL_JOBS lanes
# (default 2, the machine's cores), the hospital alone in one lane and every
# other dataset one after another in the other; each `oltsm eval` is single
# threaded. EVAL_JOBS=1 runs them one after another. The binary is copied
# once at the start so that a rebuild during the run cannot mix two versions.
set -euo pipefail
build=${1:-build}
root=$(cd "$(dirname "$0")/../.." && pwd)
data="$build/eval-data"
out="$build/eval"
shared="$root/../shared/data"
jobs=${EVAL_JOBS:-2}
mkdir -p "$data" "$out" "$root/docs/eval"
[[ -x "$build/bin/oltsm" ]] || { echo "no $build/bin/oltsm: build first" >&2; exit 2; }
rm -f "$out"/*.json "$out"/*.log  # only this run's reports become tables
oltsm="$out/oltsm.bin"
cp "$build/bin/oltsm" "$oltsm"
seed=7
start=$SECONDS

run_eval() {  # name dataset_dir base queries
  local name=$1 dir=$2 base=$3 queries=$4
  local t0=$SECONDS
  echo "== oltsm eval --dataset $dir --base $base --queries $queries --out $out/$name.json"
  "$oltsm" eval --dataset "$dir" --base "$base" --queries "$queries" --out "$out/$name.json" \
    --svg "$root/docs/eval/$name.pr.svg" >"$out/$name.log" 2>&1 || { cat "$out/$name.log" >&2; return 1; }
  python3 "$root/tests/eval/grid_png.py" "$dir/world.json" "$out/$name.json"
  echo "   $name: $((SECONDS - t0)) s"
}

echo "== generating hallway and hospital (seed $seed), importing TUM and Argoverse 2"
"$oltsm" dataset generate --world hallway --seed $seed --out "$data/hallway" >/dev/null
"$oltsm" dataset generate --world hospital --seed $seed --out "$data/hospital" >/dev/null
have_tum=0 have_av2=0
if [[ -d "$shared/tum_fr2_desk_goreloc" ]]; then
  "$oltsm" dataset import tum-fr2-desk --from "$shared/tum_fr2_desk_goreloc" --out "$data/tum" >/dev/null
  have_tum=1
else
  echo "skipping TUM: $shared/tum_fr2_desk_goreloc is absent"
fi
if [[ -d "$shared/av2_sensor_logs" ]]; then
  "$oltsm" dataset import av2 --from "$shared/av2_sensor_logs" --out "$data/av2" >/dev/null
  have_av2=1
else
  echo "skipping Argoverse 2: $shared/av2_sensor_logs is absent"
fi

lane_hospital() { run_eval hospital "$data/hospital" H0 H1,H2,H3,H4; }
lane_rest() {
  run_eval hallway "$data/hallway" LH0 LH1,LH2,LH3,LH4
  if ((have_tum)); then run_eval tum "$data/tum" map query; fi
  if ((have_av2)); then
    local base
    for base in $(python3 -c "import json,sys; print(' '.join(s['name'] for s in json.load(open(sys.argv[1]))['sessions'] if s['name'].endswith('_map')))" "$data/av2/world.json"); do
      run_eval "av2-${base%_map}" "$data/av2" "$base" "${base%_map}_query"
    done
  fi
}

if ((jobs >= 2)); then
  lane_hospital &
  pid_h=$!
  lane_rest &
  pid_r=$!
  rc=0
  wait "$pid_h" || rc=1
  wait "$pid_r" || rc=1
  ((rc == 0)) || { echo "an evaluation failed" >&2; exit 1; }
else
  lane_hospital
  lane_rest
fi

python3 "$root/tests/eval/tables.py" "$out" "$root/docs/EVALUATION.md"
echo "== tables written into docs/EVALUATION.md; plots in docs/eval/ ($((SECONDS - start)) s in all, $jobs lanes)"
