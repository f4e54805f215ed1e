#!/usr/bin/env bash
# WebSocket robot stream and operator events on the real server binary; then
# an events subscriber that stops reading, on a server with a small
# per-subscriber queue (--ws-queue-messages).
# usage: streams_test.sh SERVER_BINARY DATASET_TOOL BUILD_DIR
set -euo pipefail
SERVER=$1
DATASET_TOOL=$2
WORK="$3/streams_test.work"
rm -rf "$WORK"
mkdir -p "$WORK"
source "$(dirname "$0")/lib.sh"
trap cleanup_server EXIT
"$DATASET_TOOL" generate --world hallway --seed 7 --out "$WORK/hallway" --sessions LH0 --covariance off >/dev/null
# streams.py streams a session flat out with 8 frames in flight: a backlog
# faster than the map's pace, of which admission by sojourn (on by default)
# may refuse a share when the machine is busy; this test is about the
# stream's answers, so it runs without it.
start_server "$WORK/data" --admission-target-ms 0
$PY "$(dirname "$0")/streams.py" "127.0.0.1:$PORT" "$WORK/hallway" "$SERVER_PID" || fail "streams"
stop_server
QUEUE=32
# Without loop closure each robot's replay of the session maps its own copy
# of the hallway, so the events are many more than the queue holds (with it,
# the later robots tie to the first one's nodes and add few events).
# (Six robots flat out, every frame expected to map: admission off, as above.)
start_server "$WORK/data-resync" --ws-queue-messages "$QUEUE" --idle-timeout 120 --no-loop-closure \
  --admission-target-ms 0
$PY "$(dirname "$0")/streams_resync.py" "127.0.0.1:$PORT" "$WORK/hallway" "$SERVER_PID" "$QUEUE" ||
  fail "streams (a subscriber that stops reading)"
stop_server
# The robot stream's slow_down modes, against a token limited to 5 frames/s.
cat >"$WORK/tokens.json" <<'JSON'
{"tokens": [{"token": "stream-slow-down-admin-token", "role": "admin"},
            {"token": "stream-slow-down-robot-token", "role": "robot", "robot_id": "slow-robot",
             "rate_per_s": 5, "burst": 3}]}
JSON
start_server "$WORK/data-slow-down" --tokens "$WORK/tokens.json"
$PY "$(dirname "$0")/stream_slow_down.py" "127.0.0.1:$PORT" "$WORK/hallway" || fail "streams (slow_down modes)"
stop_server
pass "streams"
