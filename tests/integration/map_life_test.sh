#!/usr/bin/env bash
# The life of a map on the real server binary, with a generated hallway.
# usage: map_life_test.sh SERVER_BINARY DATASET_TOOL BUILD_DIR
set -euo pipefail
SERVER=$1
DATASET_TOOL=$2
WORK="$3/map_life_test.work"
rm -rf "$WORK"
mkdir -p "$WORK"
source "$(dirname "$0")/lib.sh"
trap cleanup_server EXIT
"$DATASET_TOOL" generate --world hallway --seed 7 --out "$WORK/hallway" --sessions LH0,LH1 --covariance off >/dev/null
start_server "$WORK/data"
$PY "$(dirname "$0")/map_life.py" "$BASE" "$WORK/hallway" || fail "map life"
stop_server
pass "map life"
