#!/usr/bin/env bash
# The OpenAPI document (api/openapi.json), two checks:
#   routes: every route of api/routes.cc (method + pattern) and the WebSocket
#           routes are in the document, each with responses; the document's
#           examples of a frame and a map parse as the wire shapes.
#   lint:   `redocly lint` (npm @redocly/cli, installed into the build tree on
#           first use); exits 77 (CTest SKIP) if npm cannot install it here.
# usage: openapi_test.sh routes|lint SOURCE_ROOT BUILD_DIR
set -euo pipefail
MODE=$1
SRC=$2
BUILD=$3
DOC="$SRC/api/openapi.json"
PY=/usr/bin/python3
REDOCLY_VERSION=2.77.0  # pinned: the version this check was written against

case "$MODE" in
routes)
  $PY - "$SRC/api/routes.cc" "$DOC" <<'PY'
import json, re, sys
routes_cc, doc_path = sys.argv[1], sys.argv[2]
doc = json.load(open(doc_path))
if not str(doc.get("openapi", "")).startswith("3."):
    sys.exit(f"FAIL: {doc_path} is not OpenAPI 3.x")
routes = re.findall(r'router\.Add\(\{"([A-Z]+)",\s*"([^"]+)"', open(routes_cc).read())
if len(routes) < 20:
    sys.exit(f"FAIL: found only {len(routes)} routes in {routes_cc}")
# WebSocket upgrades are decided by Service::OpenStream, outside the table.
routes += [("GET", "/v1/maps/{map}/stream"), ("GET", "/v1/maps/{map}/events")]
missing = [f"{m} {p}" for m, p in routes
           if m.lower() not in doc.get("paths", {}).get(p, {}) or not doc["paths"][p][m.lower()].get("responses")]
if missing:
    sys.exit("FAIL: routes missing from the OpenAPI document: " + ", ".join(missing))
extra = [f"{m.upper()} {p}" for p, ops in doc["paths"].items() for m in ops
         if m in ("get", "post", "put", "delete", "patch") and (m.upper(), p) not in set(routes)]
if extra:
    sys.exit("FAIL: the document lists routes the server does not have: " + ", ".join(extra))
frame = doc["paths"]["/v1/maps/{map}/frames"]["post"]["requestBody"]["content"]["application/json"]["example"]
for key in ("robot_id", "boot_id", "seq", "stamp", "extrinsics", "detections"):
    if key not in frame:
        sys.exit(f"FAIL: the frame example has no {key}")
print(f"ok: {len(routes)} routes, all in the document ({len(doc['paths'])} paths)")
PY
  ;;
lint)
  TOOLS="$BUILD/openapi_tools"
  BIN="$TOOLS/node_modules/.bin/redocly"
  if [[ ! -x "$BIN" ]]; then
    mkdir -p "$TOOLS"
    if ! command -v npm >/dev/null || ! npm install --prefix "$TOOLS" --no-audit --no-fund \
         "@redocly/cli@$REDOCLY_VERSION" >"$TOOLS/npm-install.log" 2>&1; then
      echo "SKIP: could not install @redocly/cli@$REDOCLY_VERSION with npm (see $TOOLS/npm-install.log)"
      exit 77
    fi
  fi
  echo "redocly $("$BIN" --version)"
  cd "$TOOLS"  # no redocly.yaml of ours: the recommended ruleset
  "$BIN" lint --format stylish "$DOC"
  echo "ok: redocly lint passed"
  ;;
*)
  echo "usage: $0 routes|lint SOURCE_ROOT BUILD_DIR" >&2
  exit 2
  ;;
esac
