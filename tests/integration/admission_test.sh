#!/usr/bin/env bash
# Admission by sojourn on the real server binary (admission.py): a flood of
# frames against a target below any commit time is refused in part, with
# 503, Retry-After and a problem body, and applies nothing it refused; the
# same flood on a server with admission off (--admission-target-ms 0) is
# never refused; a default server has it on (its delay on /metrics).
# Refusing, the map sheds its background work until the hold is over
# (oltsm_map_shedding on /metrics); with admission off it never does.
# usage: admission_test.sh SERVER_BINARY DATASET_TOOL BUILD_DIR
set -euo pipefail
SERVER=$1
DATASET_TOOL=$2
WORK="$3/admission_test.work"
rm -rf "$WORK"
mkdir -p "$WORK"
source "$(dirname "$0")/lib.sh"
trap cleanup_server EXIT
"$DATASET_TOOL" generate --world hallway --seed 7 --out "$WORK/hallway" --sessions LH0 --covariance off >/dev/null
cat >"$WORK/tokens.json" <<'JSON'
{"tokens": [{"token": "admission-admin-token", "role": "admin"},
            {"token": "admission-metered-token", "role": "robot", "robot_id": "metered",
             "rate_per_s": 0.001, "burst": 30}]}
JSON
start_server "$WORK/data-default" --tokens "$WORK/tokens.json"
$PY "$(dirname "$0")/admission.py" "127.0.0.1:$PORT" "$WORK/hallway" default || fail "admission default"
stop_server
start_server "$WORK/data-off" --tokens "$WORK/tokens.json" --admission-target-ms 0
$PY "$(dirname "$0")/admission.py" "127.0.0.1:$PORT" "$WORK/hallway" off || fail "admission off"
stop_server
start_server "$WORK/data-on" --tokens "$WORK/tokens.json" --admission-target-ms 0.001 --shed-hold-ms 2000
$PY "$(dirname "$0")/admission.py" "127.0.0.1:$PORT" "$WORK/hallway" on || fail "admission on"
stop_server
pass "admission"
