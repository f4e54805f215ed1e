#!/usr/bin/env bash
# SIGTERM during robot streams drains (issue 8): answered frames are committed,
# streams are closed 1001, exit 0 within 5 s.
# usage: shutdown_test.sh SERVER_BINARY DATASET_TOOL BUILD_DIR
set -euo pipefail
SERVER=$1
DATASET_TOOL=$2
WORK="$3/shutdown_test.work"
rm -rf "$WORK"
mkdir -p "$WORK"
PY=/usr/bin/python3  # Debian's python3 with python3-websockets
"$DATASET_TOOL" generate --world hallway --seed 5 --out "$WORK/hallway" --sessions LH0,LH2,LH4 --covariance off >/dev/null
$PY "$(dirname "$0")/shutdown.py" "$SERVER" "$WORK/data" "$WORK/hallway" "$WORK/server.log"
echo "ok: shutdown drains"
