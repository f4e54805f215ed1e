#!/usr/bin/env bash
# Server-level refusals and connection handling of DESIGN §6 against the real
# binary: header > 8 KB → 431; chunked in HTTP/1.0, a Transfer-Encoding not
# ending in chunked, CL with TE, differing CLs → 400 problem+json; a slow
# client cut at the request deadline; keep-alive and pipelining; the idle
# timeout; the connection cap (503 + Retry-After); WebSocket limits and close
# codes; SIGTERM → exit 0 within 5 s, WebSockets told 1001.
# usage: http_framing_test.sh SERVER_BINARY BUILD_DIR
set -euo pipefail
SERVER=$1
WORK="$2/http_framing_test.work"
rm -rf "$WORK"
mkdir -p "$WORK"
# shellcheck source=tests/integration/lib.sh
source "$(dirname "$0")/lib.sh"
trap cleanup_server EXIT
PROBE="$PY $(dirname "$0")/http_probe.py"

start_server "$WORK/data" --request-timeout 1 --idle-timeout 2

probe() { OUT=$($PROBE "$PORT" "$@") || fail "probe $1 failed: $OUT"; }

# expect_refusal STATUS WHAT: the probe saw that status as problem+json with
# Connection: close, and the server closed the connection.
expect_refusal() {
  local want=$1 what=$2
  grep -q "^HTTP/1\.[01] $want " <<<"$OUT" || fail "$what: want $want, got: $OUT"
  grep -qi '^content-type: application/problem+json' <<<"$OUT" || fail "$what: not problem+json: $OUT"
  grep -q "\"status\":$want" <<<"$OUT" || fail "$what: body lacks status $want: $OUT"
  grep -qi '^connection: close' <<<"$OUT" || fail "$what: no Connection: close: $OUT"
  grep -q '^CLOSED$' <<<"$OUT" || fail "$what: connection left open: $OUT"
  pass "$what → $want problem+json, closed"
}

big=$(head -c 9000 /dev/zero | tr '\0' 'a')
probe send "GET /healthz HTTP/1.1\r\nHost: x\r\nX-Big: $big\r\n\r\n"
expect_refusal 431 "header > 8 KB"

probe send 'POST /v1/maps HTTP/1.0\r\nHost: x\r\nTransfer-Encoding: chunked\r\n\r\n5\r\nhello\r\n0\r\n\r\n'
expect_refusal 400 "chunked in HTTP/1.0"
grep -q '"field":"transfer-encoding"' <<<"$OUT" || fail "chunked in HTTP/1.0: field not named: $OUT"

probe send 'POST /v1/maps HTTP/1.1\r\nHost: x\r\nTransfer-Encoding: gzip\r\n\r\n{"name":"smuggled","landmark_classes":["door"]}'
expect_refusal 400 "Transfer-Encoding: gzip"

probe send 'POST /v1/maps HTTP/1.1\r\nHost: x\r\nTransfer-Encoding: chunked, gzip\r\n\r\n0\r\n\r\n'
expect_refusal 400 "Transfer-Encoding: chunked, gzip"

probe send 'POST /v1/maps HTTP/1.1\r\nHost: x\r\nContent-Length: 5\r\nTransfer-Encoding: chunked\r\n\r\n0\r\n\r\n'
expect_refusal 400 "Content-Length with Transfer-Encoding"

probe send 'POST /v1/maps HTTP/1.1\r\nHost: x\r\nContent-Length: 2\r\nContent-Length: 3\r\n\r\n{}x'
expect_refusal 400 "differing Content-Lengths"

probe send 'POST /v1/maps HTTP/1.1\r\nHost: x\r\nTransfer-Encoding: chunked\r\n\r\n5000\r\n'"$(head -c 20 /dev/zero | tr '\0' 'a')"
expect_refusal 413 "chunked body over the route limit"

# None of the refused bodies reached the catalog.
req GET /v1/maps
expect_status 200 "list after refusals"
grep -q 'smuggled' <<<"$BODY" && fail "a refused body was applied: $BODY"
pass "refused requests changed nothing"

probe send 'BREW /healthz HTTP/1.1\r\nHost: x\r\n\r\n'
grep -Eq '^HTTP/1\.1 (405|501) ' <<<"$OUT" || fail "unknown method: $OUT"
pass "unknown method → $(head -n 1 <<<"$OUT" | cut -d' ' -f2)"

# A header trickled a byte per 100 ms is cut at the 1 s request deadline.
probe slow 0.1
cut=$(sed -n 's/^CUT_AFTER //p' <<<"$OUT")
awk -v t="$cut" 'BEGIN { exit !(t >= 0.8 && t < 3.0) }' || fail "slow client cut after $cut s, want ~1 s: $OUT"
grep -q '^RECEIVED HTTP/1.1 408' <<<"$OUT" || fail "slow client: no 408: $OUT"
pass "slow client cut after $cut s with 408"

probe sequential
[[ $(grep -c '^HTTP/1.1 200' <<<"$OUT") -eq 2 ]] || fail "keep-alive: $OUT"
pass "keep-alive: two requests, one connection"

probe pipeline
[[ $(grep -c '^HTTP/1.1 200' <<<"$OUT") -eq 2 ]] || fail "pipelining: $OUT"
pass "pipelining: two answers in order"

out=$(curl -sS -v -o /dev/null -o /dev/null "$BASE/healthz" "$BASE/readyz" 2>&1) || fail "curl keep-alive: $out"
grep -qi 're-using existing connection' <<<"$out" || fail "curl did not reuse the connection: $out"
pass "curl reuses the connection"

probe idle
idle=$(sed -n 's/^IDLE_CLOSED_AFTER //p' <<<"$OUT")
[[ -n "$idle" ]] || fail "idle keep-alive connection never closed: $OUT"
awk -v t="$idle" 'BEGIN { exit !(t >= 1.5 && t < 4.0) }' || fail "idle close after $idle s, want ~2 s"
pass "idle keep-alive closed after $idle s"

# WebSocket plumbing, on a real map's robot stream.
curl -fsS -o /dev/null -X POST "$BASE/v1/maps" -H 'content-type: application/json' -d '{"name":"hall"}' \
  || fail "create map hall"
probe ws /v1/maps/nomap/stream?robot=r1 text
grep -q '^HTTP/1.1 404' <<<"$OUT" || fail "ws upgrade to an unknown map: want 404, got: $OUT"
pass "ws: upgrade to an unknown map → 404"
probe ws /v1/maps/hall/stream?robot=r1 text
grep -q '^HTTP/1.1 101' <<<"$OUT" || fail "ws upgrade: $OUT"
grep -q '^FRAME 1 ' <<<"$OUT" || fail "ws text: no answer: $OUT"
pass "ws: upgrade, a text message answered"
probe ws /v1/maps/hall/stream?robot=r1 oversize
grep -q '^CLOSE 1009' <<<"$OUT" || fail "ws oversize: $OUT"
pass "ws: 70 KB message → close 1009"
probe ws /v1/maps/hall/stream?robot=r1 badutf8
grep -q '^CLOSE 1007' <<<"$OUT" || fail "ws invalid UTF-8: $OUT"
pass "ws: invalid UTF-8 → close 1007"
probe ws /v1/maps/hall/events binary
grep -q '^CLOSE 1003' <<<"$OUT" || fail "ws binary: $OUT"
pass "ws: binary → close 1003"
probe ws /v1/maps/hall/stream?robot=r1 ping
grep -q '^FRAME 10 hi' <<<"$OUT" || fail "ws ping: no pong: $OUT"
pass "ws: ping → pong"

# SIGTERM with an open WebSocket and an idle keep-alive connection: the
# WebSocket is told 1001, the process exits 0 within 5 s.
$PROBE "$PORT" ws /v1/maps/hall/events hold >"$WORK/ws_hold.out" 2>&1 &
ws_pid=$!
$PROBE "$PORT" idle >/dev/null 2>&1 &
idle_pid=$!
sleep 0.5
stop_server
wait "$ws_pid" || true
wait "$idle_pid" || true
grep -q '^CLOSE 1001' "$WORK/ws_hold.out" || fail "ws on SIGTERM: $(cat "$WORK/ws_hold.out")"
pass "SIGTERM: WebSocket closed 1001, exit 0 in ${LAST_STOP_MS} ms"

# The connection cap: 3 allowed, 3 held idle, the 4th answered 503 at once.
start_server "$WORK/data" --max-connections 3
probe cap 3
grep -q '^HTTP/1.1 503' <<<"$OUT" || fail "cap: $OUT"
grep -q '^RETRY_AFTER [0-9]' <<<"$OUT" || fail "cap: no Retry-After: $OUT"
grep -q '^AFTER HTTP/1.1 200' <<<"$OUT" || fail "cap: no service after the others closed: $OUT"
ms=$(sed -n 's/^ANSWER_MS //p' <<<"$OUT")
pass "connection cap: 503 + Retry-After in $ms ms (connect to answer), served again after"
stop_server
pass "http_framing_test: all passed"
