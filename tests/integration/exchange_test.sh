#!/usr/bin/env bash
# Export, import, metrics, stats and snapshot on the real server binary, with
# a generated hallway (issue 7); then a 10+ MB import on a fresh server (its
# peak RSS is its own). usage: exchange_test.sh SERVER DATASET_TOOL BUILD_DIR
set -euo pipefail
SERVER=$1
DATASET_TOOL=$2
WORK="$3/exchange_test.work"
rm -rf "$WORK"
mkdir -p "$WORK"
source "$(dirname "$0")/lib.sh"
trap cleanup_server EXIT
"$DATASET_TOOL" generate --world hallway --seed 7 --out "$WORK/hallway" --sessions LH0,LH1 --covariance off >/dev/null
start_server "$WORK/data"
$PY "$(dirname "$0")/exchange_check.py" "$BASE" "$WORK/hallway" "$WORK" || fail "exchange"
stop_server
start_server "$WORK/data-big"
$PY "$(dirname "$0")/exchange_big_import.py" "$BASE" "$WORK/hallway" "$SERVER_PID" || fail "exchange (big import)"
stop_server
pass "exchange"
