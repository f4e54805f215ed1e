#!/usr/bin/env bash
# `make run`: starts the server on the embedded SQLite default (./var) and
# shows it working, then keeps serving until Ctrl-C.
#   usage: clients/demo.sh BUILD_DIR HOST:PORT
set -euo pipefail
build=${1:-build}
listen=${2:-127.0.0.1:8080}
url="http://$listen"
mkdir -p var
"$build/bin/oltsm-server" --data-dir ./var --listen "$listen" &
server=$!
trap 'kill -TERM $server 2>/dev/null; wait $server 2>/dev/null || true' INT TERM EXIT
for _ in $(seq 1 100); do
  curl -fsS "$url/readyz" >/dev/null 2>&1 && break  # every map open
  kill -0 $server 2>/dev/null || { echo "server exited"; exit 1; }
  sleep 0.1
done
echo
echo "== GET $url/healthz"
curl -fsS "$url/healthz"; echo
if [[ -x "$build/bin/oltsm" && -f clients/demo_showcase.sh ]]; then
  bash clients/demo_showcase.sh "$build" "$url"
else
  curl -fsS -o /dev/null -X POST "$url/v1/maps" -H 'content-type: application/json' \
    -d '{"name":"demo","landmark_classes":["door","sign","pillar","chair"]}' 2>/dev/null || true
  echo "== GET $url/v1/maps"
  curl -fsS "$url/v1/maps"; echo
fi
echo
echo "serving at $url (data in ./var); Ctrl-C stops"
wait $server
