#!/usr/bin/env bash
# Called by clients/demo.sh once the server is up (`make run`): shows the
# product working through the `oltsm` tool, over HTTP only.
#   usage: clients/demo_showcase.sh BUILD_DIR URL
# Generates a hallway under ./var/demo-data if none is there, creates map
# "demo" if absent, replays the base session LH0 as two robots (r1: first
# half, r2: second half), localizes a few windows of the viewpoint session
# LH1, and prints the map's stats and those answers. A rerun sends the same
# (robot, boot_id, seq) again: the server answers those as duplicates.
set -uo pipefail
build=${1:-build}
url=${2:-http://127.0.0.1:8080}
oltsm="$build/bin/oltsm"
data=./var/demo-data/hallway
step() { echo; echo "== $*"; }

if [[ ! -f "$data/LH0.frames.jsonl" || ! -f "$data/LH1.frames.jsonl" ]]; then
  step "oltsm dataset generate --world hallway --seed 7 --sessions LH0,LH1 --out $data"
  timeout 60 "$oltsm" dataset generate --world hallway --seed 7 --sessions LH0,LH1 --out "$data" || exit 1
fi

step "oltsm create demo --if-absent"
timeout 10 "$oltsm" --server "$url" create demo --if-absent || exit 1

step "oltsm replay: LH0 (681 frames) as robots r1 (first half) and r2 (second half), HTTP, as fast as possible"
timeout 90 "$oltsm" --server "$url" replay --map demo --dataset "$data" --sessions LH0 --robots r1,r2 --split halves \
  --batch 8 || echo "(replay refused; the answers above say why)"

step "GET /v1/maps/demo"
timeout 10 "$oltsm" --server "$url" get /v1/maps/demo
step "GET /v1/maps/demo/nodes?limit=5"
timeout 10 "$oltsm" --server "$url" get "/v1/maps/demo/nodes?limit=5"

# The walk index localization reads trails the map by up to
# --index-refresh-ms (500 ms; docs/ARCHITECTURE.md): asked at once after the
# replay, the far half of the hallway may not be in it yet. Wait (at most
# 10 s) until the map says its index holds every mapped frame.
step "wait for the localization index to hold the replay (index_current)"
current=false
for _ in $(seq 1 100); do
  curl -fsS "$url/v1/maps/demo" 2>/dev/null | grep -q '"index_current":true' && { current=true; break; }
  sleep 0.1
done
echo "index_current: $current"

step "oltsm localize: 4 windows of the viewpoint session LH1 (reverse direction, other lane), heading known"
timeout 30 "$oltsm" --server "$url" localize --map demo --dataset "$data" --session LH1 --window 30 \
  --at 120 --every 150 --count 4 || echo "(some localize requests were refused)"
echo "(position = the robot in the component frame oltsm/demo/c<N>; true xy = the generator's world frame, for reference)"
