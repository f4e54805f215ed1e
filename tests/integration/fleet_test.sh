#!/usr/bin/env bash
# The fleet on one map (issue 8).
#   kill-loop  (make test): the kill -9 loop, OLTSM_KILL_ITERATIONS rounds (20)
#   two-robots (make test, and make bench's tests/bench/bench_fleet_merge.sh):
#              two robots mapping the two halves of a hallway at once with
#              loop closure on: one component, node count within 10 %,
#              duplicates <= 3 %, the merge on the event stream.
# usage: fleet_test.sh SERVER_BINARY DATASET_TOOL BUILD_DIR [kill-loop|two-robots]
set -euo pipefail
SERVER=$1
DATASET_TOOL=$2
mode=${4:-kill-loop}
WORK="$3/fleet_test.$mode.work"
rm -rf "$WORK"
mkdir -p "$WORK"
source "$(dirname "$0")/lib.sh"
trap cleanup_server EXIT
"$DATASET_TOOL" generate --world hallway --seed 7 --out "$WORK/hallway" --sessions LH0,LH1,LH2,LH4 --covariance off >/dev/null
if [[ $mode == two-robots ]]; then
  start_server "$WORK/data" ${OLTSM_SERVER_FLAGS:---loop-closure}
  $PY "$(dirname "$0")/fleet.py" two-robots "$BASE" "$WORK/hallway" || fail "two robots on one map (see above)"
  stop_server
  pass "fleet two robots"
  exit 0
fi
$PY "$(dirname "$0")/fleet.py" kill-loop "$SERVER" "$WORK/crash-data" "$WORK/hallway" \
  "${OLTSM_KILL_ITERATIONS:-20}" "$WORK/crash-server.log" || fail "kill -9 loop"
pass "fleet kill -9 loop"
