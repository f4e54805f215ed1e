#!/usr/bin/env bash
# Two robots mapping the two halves of a generated hallway at once (issue 8),
# with loop closure on. Reports the outcome (nodes, components, duplicates,
# merge events); make test runs the same as integration.fleet_merge, where a
# miss fails. usage: bench_fleet_merge.sh BUILD MODE OUTDIR
set -uo pipefail
build=$1
out=$3
here=$(cd "$(dirname "$0")" && pwd)
OLTSM_SERVER_FLAGS=--loop-closure bash "$here/../integration/fleet_test.sh" "$build/bin/oltsm-server" \
  "$build/bin/oltsm-dataset" "$out" two-robots 2>&1 | grep -v '"level":"info"' | tee "$out/fleet_merge.txt"
if grep -q '^ok: fleet two robots' "$out/fleet_merge.txt"; then
  echo "fleet merge: targets met"
else
  echo "fleet merge: targets MISSED (reported above; see docs/PERFORMANCE.md)"
fi
exit 0
