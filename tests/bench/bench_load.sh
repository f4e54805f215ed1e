#!/usr/bin/env bash
# Fleet load (issue 8, DESIGN §8) with the paced open-loop client oltsm-load
# (docs/LOAD.md). usage: bench_load.sh BUILD_DIR smoke|full OUTDIR
#   smoke: 4 robots × 10 frames/s for 5 s, HTTP then WebSocket (a hallway).
#   full:  32 robots × 30 frames/s for 60 s on one map (HTTP, then WebSocket);
#          a rate step for the highest rate with p99 ≤ 20 ms; 2× and 4×
#          overload against per-robot token limits (429; over HTTP and over
#          the robot stream with immediate slow_downs) and 64 robots at 2×
#          without limits (admission by sojourn, the server's default: 503),
#          again with admission off (the writer queue's rule alone); every
#          other phase runs the server's defaults; 64 robots at 4× (admission); localization p99 on a campus map while
#          ingest runs (campus frames as generated, 5/s, and the same route
#          at 30/s), then 64 robots at 2× on that map (its RSS). Every
#          phase's JSON lands in OUTDIR/load-*.json.
# Environment: BENCH_LOAD_DURATION (full main run, s, default 60),
#   BENCH_LOAD_STEPS (per-robot rates, default 5,10,20,30,40,60,80),
#   BENCH_LOAD_CAMPUS_FRAMES (campus frames pre-loaded for localization, default all),
#   BENCH_LOAD_SERVER_FLAGS (extra oltsm-server flags, e.g. --no-loop-closure).
set -euo pipefail
build=$(cd "$1" && pwd)
mode=${2:-smoke}
out=$(mkdir -p "$3" && cd "$3" && pwd)
here=$(cd "$(dirname "$0")" && pwd)
SERVER=$build/bin/oltsm-server
DATASET=$build/bin/oltsm-dataset
LOAD=$build/bin/oltsm-load
PY=/usr/bin/python3
for b in "$SERVER" "$DATASET" "$LOAD"; do
  [[ -x "$b" ]] || { echo "bench_load: $b not built"; exit 1; }
done
WORK="$build/bench-load.work"
rm -rf "$WORK"
mkdir -p "$WORK"
SERVER_PID=""
cleanup() { [[ -n "$SERVER_PID" ]] && kill -KILL "$SERVER_PID" 2>/dev/null || true; }
trap cleanup EXIT

# Tokens: robot k has an unlimited token (load-free-token-k: rate_per_s 0; a
# robot token without one is limited to 40/s, burst 80) and one limited to 30
# frames/s, burst 30 (load-rate30-token-k); plus an operator/admin.
make_tokens() {
  $PY - "$1" <<'PYEOF'
import json, sys
toks = [{"token": "load-admin-token-0000", "role": "admin"}]
for k in range(128):
    toks.append({"token": f"load-free-token-{k}", "role": "robot", "robot_id": f"load-{k}", "rate_per_s": 0})
    toks.append({"token": f"load-rate30-token-{k}", "role": "robot", "robot_id": f"load-{k}",
                 "rate_per_s": 30, "burst": 30})
json.dump({"tokens": toks}, open(sys.argv[1], "w"))
PYEOF
}

start() {  # start DATA_DIR [FLAGS...]: sets SERVER_PID, PORT
  local log="$WORK/server.$(date +%s%N).log"
  : >"$log"  # exists before the first read below (the job's redirect may come later)
  # shellcheck disable=SC2086  # BENCH_LOAD_SERVER_FLAGS is a list of flags
  "$SERVER" --data-dir "$1" --listen 127.0.0.1:0 --tokens "$WORK/tokens.json" --max-connections 512 \
    ${BENCH_LOAD_SERVER_FLAGS:-} "${@:2}" >"$log" 2>&1 &
  SERVER_PID=$!
  PORT=""
  for ((i = 0; i < 400; i++)); do
    [[ -n "$PORT" ]] && break
    PORT=$(sed -n 's/.*"msg":"listening","address":"127\.0\.0\.1:\([0-9]*\)".*/\1/p' "$log" | head -n 1)
    sleep 0.05
  done
  [[ -n "$PORT" ]] || { echo "bench_load: server did not start"; tail "$log"; exit 1; }
  for ((i = 0; i < 1200; i++)); do  # every map open (a restart on the grown map)
    grep -q '"msg":"ready"' "$log" && return 0
    sleep 0.05
  done
  echo "bench_load: server not ready"; tail "$log"; exit 1
}

stop() {
  kill -TERM "$SERVER_PID"
  wait "$SERVER_PID" || echo "bench_load: server exited $?"
  SERVER_PID=""
}

create_map() {  # create_map NAME WORLD_JSON
  local classes
  classes=$($PY -c "import json,sys; w=json.load(open(sys.argv[1])); print(json.dumps({'name': sys.argv[2], 'landmark_classes': w['landmark_classes'], 'dynamic_classes': w['dynamic_classes']}))" "$2" "$1")
  curl -sS -o /dev/null -w '%{http_code}' -X POST -H 'content-type: application/json' \
    -H 'authorization: Bearer load-admin-token-0000' -d "$classes" "http://127.0.0.1:$PORT/v1/maps" | grep -q 201 ||
    { echo "bench_load: cannot create map $1"; exit 1; }
}

# load NAME ARGS...: one oltsm-load run, JSON in $out/load-NAME.json, every
# frame's answer in $out/spans-NAME.csv (docs/LOAD.md), a table line per phase.
load() {
  local name=$1
  shift
  "$LOAD" --url "http://127.0.0.1:$PORT" --server-pid "$SERVER_PID" --out "$out/load-$name.json" \
    --spans "$out/spans-$name.csv" "$@" >/dev/null 2>"$WORK/load-$name.err" ||
    { echo "bench_load: oltsm-load $name failed"; cat "$WORK/load-$name.err"; exit 1; }
  $PY "$here/load_summary.py" "$name" "$out/load-$name.json"
}

# exporter MAP SECONDS OUT: an operator exporting MAP as JSON once a second
# (in the background, beside a load phase): status, bytes and seconds of
# each export appended to OUT.
exporter() {
  local end=$((SECONDS + $2)) t0 left
  while ((SECONDS < end)); do
    t0=$(date +%s%N)
    curl -sS -o /dev/null -H 'authorization: Bearer load-admin-token-0000' -w '%{http_code} %{size_download} %{time_total}\n' \
      "http://127.0.0.1:$PORT/v1/maps/$1/export?format=json" >>"$3" 2>/dev/null || echo "000 0 0" >>"$3"
    left=$((1000000000 - ($(date +%s%N) - t0)))
    if ((left > 0)); then sleep "0.$(printf '%09d' "$left")"; fi
  done
}

# exports_summary NAME OUT: one line on the exports a phase ran beside it.
exports_summary() {
  awk -v name="$1" '{n++; by[$1]++; if ($1 == 200) {t += $3; b = $2; if ($3 > m) m = $3}}
    END {printf "%s: %d exports (", name, n; for (k in by) printf "%s: %d ", k, by[k];
         printf "), %.1f MB each, mean %.2f s, max %.2f s\n", b / 1e6, by[200] ? t / by[200] : 0, m}' "$2"
}

make_tokens "$WORK/tokens.json"
"$DATASET" generate --world hallway --seed 11 --out "$WORK/hallway" --covariance off >/dev/null
H=$WORK/hallway
HALL=(--frames "$H/LH0.frames.jsonl" --frames "$H/LH1.frames.jsonl" --frames "$H/LH2.frames.jsonl"
      --frames "$H/LH3.frames.jsonl" --frames "$H/LH4.frames.jsonl")
$PY "$here/load_summary.py" --header

if [[ "$mode" != full ]]; then
  start "$WORK/data"
  create_map load "$H/world.json"
  load smoke-http --map load "${HALL[@]}" --robots 4 --rates 10 --duration 5 --token-prefix load-free-token-
  $PY "$here/kernel_placebo.py" "$out/load-smoke-http.json" "$out/spans-smoke-http.csv"
  load smoke-ws --map load "${HALL[@]}" --robots 4 --rates 10 --duration 5 --token-prefix load-free-token- --transport ws
  exporter load 4 "$out/exports-smoke.txt" &
  exporter_pid=$!
  load smoke-export --map load "${HALL[@]}" --robots 4 --rates 10 --duration 3 --token-prefix load-free-token-
  wait "$exporter_pid"
  exports_summary smoke-export "$out/exports-smoke.txt"
  stop
  exit 0
fi

dur=${BENCH_LOAD_DURATION:-60}
steps=${BENCH_LOAD_STEPS:-5,10,20,30,40,60,80}
# Distinct trajectories: the campus base session, one stretch per robot.
"$DATASET" generate --world campus --seed 1 --out "$WORK/campus" --sessions C0,C2 >/dev/null
# The campus table's sessions are 5 frames/s: sent at 30/s, each robot moves
# (and maps) 6× faster than it would. The same route at 30 frames/s, its
# first hour (32 robots × 30 s need 16 min), is what a 30 frames/s robot
# sends: the phase "localize-under-ingest-30hz" below.
"$DATASET" generate --world campus --seed 1 --out "$WORK/campus30" --sessions C2 --rate-hz 30 \
  --max-duration 3600 >/dev/null
# Overload phases: the same route at 10 and 20 frames/s, so that 60 and 120
# frames/s (2× and 4× a 30/s token limit) are the 1× robots sending more often,
# not moving faster: the frames a limit admits carry as much new ground each
# as at 1× (with the 5/s session the admitted frames would be 0.4 s / 0.8 s of
# travel apart, not 0.2 s). 1920 s each: 32 robots × 60 s of route.
# The 10 frames/s route is 3840 s long: 64 robots × 60 frames/s for 10 s
# (the 4× phase below) need that many distinct frames.
"$DATASET" generate --world campus --seed 1 --out "$WORK/campus10" --sessions C2 --rate-hz 10 \
  --max-duration 3840 >/dev/null
"$DATASET" generate --world campus --seed 1 --out "$WORK/campus20" --sessions C2 --rate-hz 20 \
  --max-duration 1920 >/dev/null
# The ~1.6 GB just written would otherwise be written back during the first
# phase, behind the server's fsyncs (a 195 ms p99 in the first 60 s run).
sync
C=$WORK/campus
start "$WORK/data"
create_map load "$C/world.json"
load main-http --map load --frames "$C/C0.frames.jsonl" --robots 32 --rates 30 --duration "$dur" --token-prefix load-free-token-
load main-ws --map load --frames "$C/C2.frames.jsonl" --robots 32 --rates 30 --duration "$dur" --token-prefix load-free-token- --transport ws
load step-http --map load --frames "$C/C0.frames.jsonl" --robots 32 --rates "$steps" --duration 10 --gap 3 --token-prefix load-free-token-
# Overload against the per-robot token limit (30/s): 2× and 4× the allowed rate.
load over2x-429 --map load --frames "$WORK/campus10/C2.frames.jsonl" --robots 32 --rates 60 --duration 10 \
  --token-prefix load-rate30-token-
load over4x-429 --map load --frames "$WORK/campus20/C2.frames.jsonl" --robots 32 --rates 120 --duration 10 \
  --token-prefix load-rate30-token-
# The same over the robot stream, its slow_downs sent at once (slow_down=immediate):
# an HTTP/1.1 refusal leaves only after the answers ahead of it on its connection.
load over2x-429-ws --map load --frames "$WORK/campus10/C2.frames.jsonl" --robots 32 --rates 60 --duration 10 \
  --token-prefix load-rate30-token- --transport ws --ws-slow-down immediate
load over4x-429-ws --map load --frames "$WORK/campus20/C2.frames.jsonl" --robots 32 --rates 120 --duration 10 \
  --token-prefix load-rate30-token- --transport ws --ws-slow-down immediate
# 64 connections at 2× the target aggregate (1920 frames/s), no token limit:
# admission by sojourn (on by default, docs/SERVER.md) refuses a share (503)
# before parsing.
load over2x-64conn-admission --map load --frames "$C/C0.frames.jsonl" --robots 64 --rates 30 --duration 10 \
  --token-prefix load-free-token-
# 64 connections at 4× (3840 frames/s), no token limit: past the server's
# capacity (about 1,900-2,000 frames/s here since the twenty-second session,
# when 2× stopped being past it; 1,700-2,400 with the busy syncs of the
# twenty-fourth, as the machine's speed varies; 2,400-3,000 ad hoc and 2,356 in
# the full script since a fold writes each row's last state only, twenty-fifth),
# admission refuses a third to a half. The 10 frames/s route sent at 60/s
# runs its stamps 6× faster than the wall clock, as the 5 frames/s route
# does at 30/s in the phases above: the same robots
# sending twice as often, not moving twice as fast (with the 5 frames/s
# route, stamps would run 12× fast and so would the loop-closure checks
# spaced by them).
load over4x-64conn-admission --map load --frames "$WORK/campus10/C2.frames.jsonl" --robots 64 --rates 60 \
  --duration 10 --token-prefix load-free-token-
# Whether the guest kernel's bursts (kdamond: docs/LOAD.md "Kernel work")
# hold this phase's tail: p99 clear of them against clear of shifted windows.
$PY "$here/kernel_placebo.py" "$out/load-over4x-64conn-admission.json" "$out/spans-over4x-64conn-admission.csv"
# The same over the robot stream, its slow_downs sent at once: admission's
# refusals then leave ahead of the answers still committing on their
# connection, which HTTP/1.1 cannot do.
load over4x-64conn-admission-ws --map load --frames "$WORK/campus10/C2.frames.jsonl" --robots 64 --rates 60 \
  --duration 10 --token-prefix load-free-token- --transport ws --ws-slow-down immediate
stop
# The same with admission off (--admission-target-ms 0): only the writer
# queue's rules refuse (503): once 20 ms of mapping are queued
# (--max-queue-delay-ms), or once the oldest queued request has waited 5 ms
# (--max-queue-wait-ms, which with admission off applies at any load).
start "$WORK/data" --admission-target-ms 0
load over2x-64conn --map load --frames "$C/C0.frames.jsonl" --robots 64 --rates 30 --duration 10 --token-prefix load-free-token-
stop

# Localization on a large map while ingest runs: pre-load the campus, then localize during a 32 × 30 run.
start "$WORK/data-loc"
create_map campus "$C/world.json"
$PY "$here/load_prefill.py" "http://127.0.0.1:$PORT" campus "$C/C0.frames.jsonl" load-admin-token-0000 \
  "${BENCH_LOAD_CAMPUS_FRAMES:-0}"
load localize-under-ingest --map campus --frames "$C/C2.frames.jsonl" --robots 32 --rates 30 --duration 30 \
  --token-prefix load-free-token- --localize-frames "$C/C2.frames.jsonl" --localize-rate 4 \
  --localize-token load-admin-token-0000
# The same with frames stamped at 30 Hz (the robots move at 1 m/s, not 6).
load localize-under-ingest-30hz --map campus --frames "$WORK/campus30/C2.frames.jsonl" --robots 32 --rates 30 \
  --duration 30 --token-prefix load-free-token- --localize-frames "$C/C2.frames.jsonl" --localize-rate 4 \
  --localize-token load-admin-token-0000
# An operator exporting the whole map (JSON, tens of MB) once a second while
# the fleet maps: exports are built on their own thread (docs/ARCHITECTURE.md).
exporter campus 31 "$out/exports-under-ingest.txt" &
exporter_pid=$!
load export-under-ingest --map campus --frames "$C/C2.frames.jsonl" --robots 32 --rates 30 --duration 30 \
  --token-prefix load-free-token-
wait "$exporter_pid"
exports_summary export-under-ingest "$out/exports-under-ingest.txt"
# Memory bound (DESIGN §8): the same 10k+-node map, 64 connections at 2× the target aggregate.
load over2x-64conn-10k --map campus --frames "$C/C2.frames.jsonl" --robots 64 --rates 30 --duration 10 \
  --token-prefix load-free-token-
stop
