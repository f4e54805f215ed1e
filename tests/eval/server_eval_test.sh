#!/usr/bin/env bash
# `oltsm eval --eval-server` against the real server binary (issue 10): a small
# generated hallway (LH0 as the base, LH1 as the query session, the first
# $QUERIES windows of each), evaluated in process and through the server.
# Checks: both reports have the layout (`oltsm eval` validates before it
# writes; checked again here), the server report says where ours ran and that
# the baselines stayed in process, the baselines' numbers are identical (same
# windows, same in-process map), ours' AP through the server is within 0.05
# of in process, and the temporary map is gone afterwards.
#   usage: server_eval_test.sh SERVER_BIN OLTSM_BIN WORK_DIR [QUERIES]
set -euo pipefail
SERVER=$1
OLTSM=$2
WORK=$3/server_eval
QUERIES=${4:-4}
here=$(cd "$(dirname "$0")" && pwd)
rm -rf "$WORK"
mkdir -p "$WORK"
# shellcheck source=../integration/lib.sh
source "$here/../integration/lib.sh"
trap cleanup_server EXIT

"$OLTSM" dataset generate --world hallway --seed 7 --sessions LH0,LH1 --out "$WORK/data" >/dev/null ||
  fail "dataset generate"
start_server "$WORK/var"

"$OLTSM" eval --dataset "$WORK/data" --base LH0 --queries LH1 --max-queries "$QUERIES" \
  --out "$WORK/in_process.json" >"$WORK/in_process.log" 2>&1 || { cat "$WORK/in_process.log" >&2; fail "eval in process"; }
pass "eval in process"
"$OLTSM" eval --dataset "$WORK/data" --base LH0 --queries LH1 --max-queries "$QUERIES" --eval-server "$BASE" \
  --out "$WORK/server.json" >"$WORK/server.log" 2>&1 || { cat "$WORK/server.log" >&2; fail "eval --server"; }
pass "eval --server"

$PY - "$WORK/in_process.json" "$WORK/server.json" <<'EOF' || fail "reports differ"
import json, sys
local, remote = (json.load(open(p)) for p in sys.argv[1:3])

def check_layout(r, name):
    for k in ("dataset", "seed", "base", "machine", "mapping", "localization", "parameters"):
        assert k in r, f"{name}: no {k}"
    for k in ("nodes", "true_objects", "node_precision", "object_recall", "duplicate_rate", "layout_rmse_m",
              "map_bytes", "export_bytes", "grid_bytes", "grid_png_bytes"):
        assert k in r["mapping"], f"{name}: no mapping.{k}"
    for method in ("oltsm", "xview", "histogram"):
        for s, v in r["localization"][method].items():
            for k in ("auc", "success_rate", "median_position_error_m", "queries", "timing_ms"):
                assert k in v, f"{name}: no localization.{method}.{s}.{k}"
            for k in ("descriptor", "matching", "verification"):
                assert k in v["timing_ms"], f"{name}: no timing_ms.{k}"
        assert method in r["parameters"], f"{name}: no parameters.{method}"

check_layout(local, "in process")
check_layout(remote, "server")
assert local["mode"] == "in_process", local.get("mode")
assert remote["mode"] == "server", remote.get("mode")
assert remote["server"]["url"].startswith("http://127.0.0.1:"), remote["server"]
assert "in process" in remote["server"]["baselines"]
assert remote["parameters"]["oltsm"]["answered_by"] == "server"
assert "answered_by" not in remote["parameters"]["xview"]
sm = remote["server"]["mapping"]
assert sm["nodes"] > 0 and sm["map_bytes"] is not None and sm["map_bytes"] > 0, sm
print(f"server map: {sm['nodes']} nodes (in process {local['mapping']['nodes']}), "
      f"node precision {sm['node_precision']:.3f} ({local['mapping']['node_precision']:.3f}), "
      f"layout RMSE {sm['layout_rmse_m']:.2f} m ({local['mapping']['layout_rmse_m']:.2f})")
# The baselines ran in process on the same windows: identical numbers.
for method in ("xview", "histogram"):
    a, b = local["localization"][method]["LH1"], remote["localization"][method]["LH1"]
    for k in ("auc", "success_rate", "queries", "accepted", "correct_accepted"):
        assert a[k] == b[k], f"{method} {k}: {a[k]} in process vs {b[k]} with --server"
    assert local["parameters"][method]["threshold"] == remote["parameters"][method]["threshold"], method
# Ours through the server: the same query graphs against the same mapper's
# map; AP within 0.05 (base windows and the query session).
for method in ("oltsm", "oltsm_heading_withheld"):
    a, b = local["localization"][method]["LH1"], remote["localization"][method]["LH1"]
    assert a["queries"] == b["queries"], (method, a["queries"], b["queries"])
    for what, x, y in (("LH1 AP", a["auc"], b["auc"]),
                       ("LH0 AP", local["parameters"][method]["base_auc"], remote["parameters"][method]["base_auc"])):
        print(f"{method} {what}: in process {x:.3f}, server {y:.3f}")
        assert abs(x - y) <= 0.05, f"{method} {what}: in process {x:.3f} vs server {y:.3f}"
EOF
pass "server-mode report validates; ours' AP within 0.05 of in process; baselines identical"

req GET /v1/maps
expect_status 200 "GET /v1/maps"
if grep -q '"eval-' "$WORK/body"; then fail "the temporary map was not deleted: $BODY"; fi
pass "temporary map deleted"
stop_server
pass "server stopped"
