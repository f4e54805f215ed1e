#!/usr/bin/env bash
# The life of a map through the real server binary and curl (issue 2):
# create, list, fetch; malformed, incomplete, mistyped and oversized bodies
# each answered 4xx problem+json naming the fault and changing nothing;
# restart on the same directory keeps the map; delete.
# usage: maps_test.sh SERVER_BINARY BUILD_DIR
set -euo pipefail
SERVER=$1
WORK="$2/maps_test.work"
rm -rf "$WORK"
mkdir -p "$WORK"
# shellcheck source=tests/integration/lib.sh
source "$(dirname "$0")/lib.sh"
trap cleanup_server EXIT
DATA="$WORK/data"

start_server "$DATA"

req GET /healthz
expect_status 200 "GET /healthz"
pass "healthz 200"

req POST /v1/maps -H 'Content-Type: application/json' --data-binary '{"name":"hall","landmark_classes":["door","sign"]}'
expect_status 201 "create hall"
grep -q '"hall"' <<<"$BODY" || fail "create answer does not name the map: $BODY"
pass "create 201"

req GET /v1/maps
expect_status 200 "list"
grep -q '"hall"' <<<"$BODY" || fail "list lacks hall: $BODY"
pass "list has hall"

req GET /v1/maps/hall
expect_status 200 "fetch hall"
grep -q '"door"' <<<"$BODY" || fail "fetched map lacks its classes: $BODY"
pass "fetch 200"

# Log lines: one per request, the path without its query, no headers.
req GET '/v1/maps?page_token=s3cr3tquery' -H 'Authorization: Bearer s3cr3ttoken'
grep -q 's3cr3t' "$SERVER_LOG" && fail "a query string or token reached the log"
grep -q '"msg":"request","method":"GET","path":"/v1/maps","status":[0-9]*,"duration_us":[0-9]*,"bytes":[0-9]*,"remote":"127.0.0.1:[0-9]*"' \
  "$SERVER_LOG" || fail "no request log line for GET /v1/maps"
pass "request log lines: path without query, no token"

req GET /v1/maps
LIST_BEFORE=$BODY

# Each bad body: 4xx problem+json naming the fault, and the list unchanged.
bad() {  # bad STATUS WHAT FIELD_REGEX BODY [curl args...]
  local want=$1 what=$2 field=$3 body=$4
  shift 4
  req POST /v1/maps -H 'Content-Type: application/json' --data-binary "$body" "$@"
  expect_problem "$want" "$what" "$field"
  cp "$WORK/headers" "$WORK/bad_headers"
  req GET /v1/maps
  [[ "$BODY" == "$LIST_BEFORE" ]] || fail "$what changed the maps: $BODY"
  pass "$what → $want problem+json, nothing changed"
}
bad 400 "malformed JSON" "" '{"name":"broken","landmark_classes":["door"'
bad 400 "missing field" "/?name" '{"landmark_classes":["door"]}'
bad 400 "wrong field type" "/?name" '{"name":42,"landmark_classes":["door"]}'

# Oversized (> 16 KB for /v1/maps): answered 413 before the connection
# closes, with Connection: close — whether curl waits for 100-continue
# (default) or sends the whole body at once (Expect: disabled).
big="$WORK/big.json"
{
  printf '{"name":"big","landmark_classes":["'
  head -c 20000 /dev/zero | tr '\0' 'a'
  printf '"]}'
} >"$big"
for expect in "" "Expect:"; do
  bad 413 "oversized body${expect:+ (no 100-continue)}" "" "@$big" ${expect:+-H "$expect"}
  grep -qi '^connection: close' "$WORK/bad_headers" || fail "413 without Connection: close: $(cat "$WORK/bad_headers")"
done

# The same map survives a restart on the same directory.
stop_server
pass "SIGTERM → exit 0 in ${LAST_STOP_MS} ms"
start_server "$DATA"
req GET /v1/maps/hall
expect_status 200 "fetch hall after restart"
req GET /v1/maps
grep -q '"hall"' <<<"$BODY" || fail "list after restart lacks hall: $BODY"
pass "restart keeps hall"

# A restart answers while its maps open: a 40k-node map (a few hundred ms to
# open) is 503 with Retry-After until the "ready" line, /readyz 503 and
# /healthz 200 meanwhile; then it answers.
req POST /v1/maps -H 'Content-Type: application/json' --data-binary '{"name":"campus","landmark_classes":["door","sign"]}'
expect_status 201 "create campus"
python3 -c '
import json
print(json.dumps({"nodes": [{"id": k + 1, "class": "door" if k % 2 else "sign",
                             "position": {"x": 2.0 * (k % 200), "y": 2.0 * (k // 200), "z": 1.0}}
                            for k in range(40000)]}))' >"$WORK/campus.json"
req POST /v1/maps/campus/import -H 'Content-Type: application/json' --data-binary @"$WORK/campus.json" --max-time 120
expect_status 200 "import 40k nodes into campus"
stop_server
start_server_listening "$DATA"
req GET /v1/maps/campus
expect_problem 503 "campus while it opens"
grep -qi '^retry-after: 1' "$WORK/headers" || fail "503 while opening without Retry-After: $(cat "$WORK/headers")"
grep -q 'opening' <<<"$BODY" || fail "503 while opening does not say so: $BODY"
req GET /readyz
expect_status 503 "readyz while a map opens"
req GET /healthz
expect_status 200 "healthz while a map opens"
grep -q '"msg":"ready"' "$SERVER_LOG" && fail "ready before the 40k-node map could have opened"
wait_ready
req GET /v1/maps/campus
expect_status 200 "campus once open"
grep -q '"nodes":40000' <<<"$BODY" || fail "campus lacks its 40000 nodes: $BODY"
req GET /readyz
expect_status 200 "readyz once every map is open"
req DELETE /v1/maps/campus
expect_status 204 "delete campus"
pass "a map opening after a restart is 503 with Retry-After, then answers"

req DELETE /v1/maps/hall
expect_status 204 "delete hall"
req GET /v1/maps/hall
expect_problem 404 "fetch deleted hall"
req GET /v1/maps
grep -q '"hall"' <<<"$BODY" && fail "list still has hall after delete: $BODY"
pass "delete 204, then 404"

stop_server
start_server "$DATA"
req GET /v1/maps/hall
expect_problem 404 "deleted hall after restart"
stop_server
pass "maps_test: all passed"
