#!/usr/bin/env bash
# The fleet on one map (issue 8).
#   kill-loop  (make test): the kill -9 loop, OLTSM_KILL_ITERATIONS rounds (20)
#   two-robots (make bench, tests/bench/bench_fleet_merge.sh): two robots
#              mapping the two halves of a hallway at once; its targets are
#              not met yet (docs/PERFORMANCE.md "Fleet load"), so it reports.
# usage: fleet_test.sh SERVER_BINARY DATASET_TOOL BUILD_DIR [kill-loop|two-robots]
set -euo pipefail
SERVER=$1
DATASET_TOOL=$2
WORK="$3/fleet_test.work"
rm -rf "$WORK"
mkdir -p "$WORK"
source "$(dirname "$0")/lib.sh"
trap cleanup_server EXIT
"$DATASET_TOOL" generate --world hallway --seed 7 --out "$WORK/hallway" --sessions LH0,LH1,LH2,LH4 --covariance off >/dev/null
mode=${4:-kill-loop}
if [[ $mode == two-robots ]]; then
  start_server "$WORK/data" ${OLTSM_SERVER_FLAGS:-}
  $PY "$(dirname "$0")/fleet.py" two-robots "$BASE" "$WORK/hallway" || fail "two robots on one map (see above)"
  stop_server
  pass "fleet two robots"
  exit 0
fi
$PY "$(dirname "$0")/fleet.py" kill-loop "$SERVER" "$WORK/crash-data" "$WORK/hallway" \
  "${OLTSM_KILL_ITERATIONS:-20}" "$WORK/crash-server.log" || fail "kill -9 loop"
pass "fleet kill -9 loop"
