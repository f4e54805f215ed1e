#!/usr/bin/env bash
# Hostile input and the access matrix on the real server, with a tokens file.
# usage: hostile_test.sh SERVER_BINARY DATASET_TOOL BUILD_DIR
set -euo pipefail
SERVER=$1
DATASET_TOOL=$2
WORK="$3/hostile_test.work"
rm -rf "$WORK"
mkdir -p "$WORK"
source "$(dirname "$0")/lib.sh"
trap cleanup_server EXIT
"$DATASET_TOOL" generate --world hallway --seed 7 --out "$WORK/hallway" --sessions LH0 --covariance off >/dev/null
cat >"$WORK/tokens.json" <<'JSON'
{"tokens": [
  {"token": "admin-token-0123456789abcdef", "role": "admin"},
  {"token": "operator-token-0123456789abcd", "role": "operator", "maps": ["hall"]},
  {"token": "robot-r1-token-0123456789abcd", "role": "robot", "robot_id": "r1", "maps": ["hall"], "rate_per_s": 1000, "burst": 1000},
  {"token": "robot-r9-token-0123456789abcd", "role": "robot", "robot_id": "r9", "maps": ["yard"]}
]}
JSON
start_server "$WORK/data" --tokens "$WORK/tokens.json"
$PY "$(dirname "$0")/hostile.py" 127.0.0.1 "$PORT" "$WORK/hallway" || fail "hostile input / access"
grep -q 'token-0123456789' "$SERVER_LOG" && fail "a token appears in the server log"
stop_server
pass "hostile input and access matrix"
