# Shared by the integration scripts: start and stop the real server binary on
# a free port with a data directory in the build tree, and small assertions.
# Sourced; expects $SERVER (binary) and $WORK (a fresh directory) to be set.

PY=/usr/bin/python3  # Debian's python3 (raw sockets, websockets), not pyenv's
SERVER_PID=""
PORT=""
BASE=""

fail() {
  echo "FAIL: $*" >&2
  if [[ -n "${SERVER_LOG:-}" && -f "$SERVER_LOG" ]]; then
    echo "--- last lines of $SERVER_LOG" >&2
    tail -n 40 "$SERVER_LOG" >&2
  fi
  exit 1
}

pass() { echo "ok: $*"; }

# start_server_listening DATA_DIR [extra server flags...]: starts the server
# on 127.0.0.1:0 and sets PORT and BASE from its "listening" log line; its
# maps may still be opening (503 until its "ready" line).
start_server_listening() {
  local data=$1
  shift
  SERVER_LOG="$WORK/server.$(date +%s%N).log"
  # Created here: the background job's redirect opens it only when the job
  # runs, and the first read below may come first (sed would fail).
  : >"$SERVER_LOG"
  "$SERVER" --data-dir "$data" --listen 127.0.0.1:0 "$@" >"$SERVER_LOG" 2>&1 &
  SERVER_PID=$!
  local i
  for ((i = 0; i < 200; i++)); do
    PORT=$(sed -n 's/.*"msg":"listening","address":"127\.0\.0\.1:\([0-9]*\)".*/\1/p' "$SERVER_LOG" | head -n 1)
    [[ -n "$PORT" ]] && break
    kill -0 "$SERVER_PID" 2>/dev/null || fail "server exited at start"
    sleep 0.05
  done
  [[ -n "$PORT" ]] || fail "no listening line within 10 s"
  BASE="http://127.0.0.1:$PORT"
}

# wait_ready: waits for the server's "ready" line (every map open).
wait_ready() {
  local i
  for ((i = 0; i < 600; i++)); do
    grep -q '"msg":"ready"' "$SERVER_LOG" && return 0
    kill -0 "$SERVER_PID" 2>/dev/null || fail "server exited at start"
    sleep 0.05
  done
  fail "no ready line within 30 s"
}

# start_server DATA_DIR [extra server flags...]: start_server_listening,
# then wait_ready.
start_server() {
  start_server_listening "$@"
  wait_ready
}

# stop_server: SIGTERM; asserts exit status 0 within 5 s.
stop_server() {
  [[ -n "$SERVER_PID" ]] || return 0
  local start end rc=0
  start=$(date +%s%N)
  kill -TERM "$SERVER_PID"
  local i
  for ((i = 0; i < 100; i++)); do
    kill -0 "$SERVER_PID" 2>/dev/null || break
    sleep 0.05
  done
  if kill -0 "$SERVER_PID" 2>/dev/null; then
    kill -KILL "$SERVER_PID"
    fail "server still running 5 s after SIGTERM"
  fi
  wait "$SERVER_PID" || rc=$?
  end=$(date +%s%N)
  SERVER_PID=""
  [[ $rc -eq 0 ]] || fail "server exited $rc after SIGTERM"
  LAST_STOP_MS=$(((end - start) / 1000000))
}

cleanup_server() {
  if [[ -n "$SERVER_PID" ]] && kill -0 "$SERVER_PID" 2>/dev/null; then
    kill -KILL "$SERVER_PID" 2>/dev/null || true
  fi
}

# req METHOD PATH [curl args...]: sets STATUS, CTYPE, BODY (file $WORK/body).
req() {
  local method=$1 path=$2
  shift 2
  local out
  out=$(curl -sS -X "$method" -o "$WORK/body" -D "$WORK/headers" -w '%{http_code} %{content_type}' \
    --max-time 10 "$@" "$BASE$path") || fail "curl $method $path failed (exit $?)"
  STATUS=${out%% *}
  CTYPE=${out#* }
  BODY=$(cat "$WORK/body")
}

expect_status() {  # expect_status WANT WHAT
  [[ "$STATUS" == "$1" ]] || fail "$2: status $STATUS, want $1; body: $BODY"
}

# expect_problem STATUS WHAT [FIELD_REGEX]: a problem+json with that status,
# its "status" member equal, and (when given) a "field" matching FIELD_REGEX.
expect_problem() {
  local want=$1 what=$2 field=${3:-}
  expect_status "$want" "$what"
  [[ "$CTYPE" == application/problem+json* ]] || fail "$what: content type '$CTYPE', want application/problem+json"
  grep -q "\"status\":$want" <<<"$BODY" || fail "$what: problem body lacks \"status\":$want: $BODY"
  grep -q '"detail":"[^"]' <<<"$BODY" || fail "$what: problem body has no detail: $BODY"
  if [[ -n "$field" ]]; then
    grep -Eq "\"field\":\"$field\"" <<<"$BODY" || fail "$what: problem does not name field $field: $BODY"
  fi
}
