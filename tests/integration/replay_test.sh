#!/usr/bin/env bash
# `oltsm replay` re-sends what the server refuses for now (client::
# PostResending, RetryAfterMs): two robots whose tokens allow 40 frames/s
# (burst 5) replay 80 frames each as fast as they can, one over HTTP (429s),
# one over the robot stream (slow_downs of reason rate). Each must end with
# all 80 frames acknowledged, none a duplicate, refusals counted in
# refused_and_resent, and the map's last committed seq for the robot its
# 80th frame's.
# usage: replay_test.sh SERVER_BINARY DATASET_TOOL OLTSM_TOOL BUILD_DIR
set -euo pipefail
SERVER=$1
DATASET_TOOL=$2
OLTSM=$3
WORK="$4/replay_test.work"
rm -rf "$WORK"
mkdir -p "$WORK"
source "$(dirname "$0")/lib.sh"
trap cleanup_server EXIT
"$DATASET_TOOL" generate --world hallway --seed 7 --out "$WORK/hallway" --sessions LH0 --covariance off >/dev/null
cat >"$WORK/tokens.json" <<'JSON'
{"tokens": [{"token": "replay-admin-token-0", "role": "admin"},
            {"token": "replay-robot-http-token", "role": "robot", "robot_id": "r-http", "rate_per_s": 40, "burst": 5},
            {"token": "replay-robot-ws-token", "role": "robot", "robot_id": "r-ws", "rate_per_s": 40, "burst": 5}]}
JSON
start_server "$WORK/data" --tokens "$WORK/tokens.json"
$PY - "$BASE" "$WORK/hallway/world.json" <<'PYEOF' || fail "create the map"
import json, sys, urllib.request
world = json.load(open(sys.argv[2]))
req = urllib.request.Request(sys.argv[1] + "/v1/maps", method="POST", data=json.dumps(
    {"name": "hall", "landmark_classes": world["landmark_classes"], "dynamic_classes": world["dynamic_classes"]}).encode())
req.add_header("content-type", "application/json")
req.add_header("authorization", "Bearer replay-admin-token-0")
urllib.request.urlopen(req, timeout=30)
PYEOF
N=80
for transport in http ws; do
  robot="r-$transport"
  "$OLTSM" --server "$BASE" --token "replay-robot-$transport-token" --format json replay --map hall \
    --dataset "$WORK/hallway" --sessions LH0 --limit "$N" --robots "$robot" --transport "$transport" --quiet \
    >"$WORK/$transport.json" || fail "$transport: oltsm replay failed: $(cat "$WORK/$transport.json")"
  $PY - "$BASE" "$WORK/$transport.json" "$WORK/hallway/LH0.frames.jsonl" "$robot" "$N" <<'PYEOF' || fail "$transport"
import json, sys, urllib.request
base, out, frames, robot, n = sys.argv[1], json.load(open(sys.argv[2])), sys.argv[3], sys.argv[4], int(sys.argv[5])
last_seq = [json.loads(l) for l in open(frames) if l.strip()][n - 1]["seq"]
def bad(msg):
    print("FAIL:", msg, json.dumps(out))
    sys.exit(1)
if "error" in out or out["frames_acknowledged"] != n or out["duplicates"] != 0:
    bad(f"want {n} frames acknowledged, none duplicate, no error")
if out["refused_and_resent"] <= 0:
    bad("a 40 frames/s token replayed flat out must have been refused (and the frames re-sent)")
req = urllib.request.Request(f"{base}/v1/maps/hall/robots/{robot}")
req.add_header("authorization", "Bearer replay-admin-token-0")
view = json.load(urllib.request.urlopen(req, timeout=30))
if view.get("last_committed_seq") != last_seq:
    bad(f"last committed seq {view.get('last_committed_seq')}, want the {n}th frame's {last_seq}")
print(f"ok: {robot}: {n} frames acknowledged after {out['refused_and_resent']} refusals re-sent; "
      f"last committed seq {last_seq}")
PYEOF
done
stop_server
pass "replay re-sends refused frames"
