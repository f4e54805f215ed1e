"""A 10+ MB import on the real server (issue 7): the body is read by SAX
events into import records, no DOM of the document (docs/API.md "Import").

- A survey of a lattice of nodes (every attribute of the export shape) with
  explicit edges, over 10 MB: 200, every node and edge in the map.
- The same body with one fault deep inside (a number where nodes[k].class
  belongs) and the same body cut short: 400 problem+json naming the field
  (a JSON pointer) or the syntax error, and the map unchanged.
- The server's VmHWM (peak RSS) before and after the big import is printed.
- Parsed as it streams: a body whose syntax error sits in its first MB is
  answered 400 (naming the byte) while the client has sent only that MB of
  the 10+ MB it announced; a request the header alone refuses (unknown map,
  wrong content type with Expect: 100-continue) is answered before any body
  byte is sent, without 100 Continue.

usage: exchange_big_import.py BASE_URL DATASET_DIR SERVER_PID
"""
import json
import os
import re
import socket
import sys
import time
import urllib.error
import urllib.request

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from fleet_lib import proc_status_kb  # noqa: E402

BASE, DATA, PID = sys.argv[1], sys.argv[2], int(sys.argv[3])
SIDE = 103  # SIDE² nodes, ~2·SIDE² edges
MIN_BYTES = 10 * 1024 * 1024


def fail(msg):
    print("FAIL:", msg)
    sys.exit(1)


def ok(msg):
    print("ok:", msg)


def call(method, path, body=None, raw=None):
    data = raw if raw is not None else (json.dumps(body).encode() if body is not None else None)
    req = urllib.request.Request(BASE + path, data=data, method=method)
    if data is not None:
        req.add_header("content-type", "application/json")
    try:
        with urllib.request.urlopen(req, timeout=120) as r:
            return r.status, r.headers.get("content-type", ""), json.loads(r.read())
    except urllib.error.HTTPError as e:
        return e.code, e.headers.get("content-type", ""), json.loads(e.read())


def status_kb(field):
    return proc_status_kb(PID, field)


world = json.load(open(f"{DATA}/world.json"))
classes = world["landmark_classes"]
status, _, _ = call("POST", "/v1/maps", {"name": "big", "landmark_classes": classes,
                                         "dynamic_classes": world["dynamic_classes"]})
if status != 201:
    fail(f"create map: {status}")

# A lattice survey, 2 m apart, with the attributes an export carries.
nodes, edges = [], []
for r in range(SIDE):
    for c in range(SIDE):
        nid = r * SIDE + c + 1
        nodes.append({"id": nid, "class": classes[nid % len(classes)], "state": "active", "colour": "white",
                      "mean_score": 0.83, "observations": 41,
                      "first_seen": {"sec": 1700000000, "nanosec": 0, "robot": "survey-1"},
                      "last_seen": {"sec": 1700000100, "nanosec": 500, "robot": "survey-1"},
                      "existence_belief": 1.0, "miss_passes": 0, "miss_sessions": 0,
                      "extra": {"survey": "hall-2023", "tag": f"r{r}c{c}",
                                "note": f"row {r}, column {c}: " + "surveyed by total station; " * 9},
                      "position": {"component": 1, "frame_id": "oltsm/hall/c1",
                                   "x": 2.0 * c, "y": 2.0 * r, "z": 1.1 + 0.01 * (nid % 7)}})
        for dr, dc in ((0, 1), (1, 0)):
            if r + dr < SIDE and c + dc < SIDE:
                edges.append({"i": nid, "j": (r + dr) * SIDE + (c + dc) + 1,
                              "d": {"x": 2.0 * dc, "y": 2.0 * dr, "z": 0.0},
                              "covariance": [0.01, 0, 0, 0, 0.01, 0, 0, 0, 0.01], "n_obs": 12, "rejected": 0})
doc = {"format": "oltsm-map-export", "format_version": 1, "revision": 57, "classes": classes,
       "components": [{"id": 1, "frame_id": "oltsm/hall/c1", "nodes": len(nodes)}],
       "edges": edges, "nodes": nodes, "aliases": []}
body = json.dumps(doc, sort_keys=True).encode()
if len(body) < MIN_BYTES:
    fail(f"the survey is only {len(body)} bytes")

# A parse alone first (a fault in the last node: the whole body is read and
# decoded, nothing applied), then the big import; each peak is printed.
last_bad = json.loads(body)
last_bad["nodes"][-1]["class"] = 7
last_bad_body = json.dumps(last_bad, sort_keys=True).encode()
hwm_p0 = status_kb("VmHWM")
status, _, problem = call("POST", "/v1/maps/big/import", raw=last_bad_body)
hwm_p1 = status_kb("VmHWM")
if status != 400 or problem.get("field") != f"/nodes/{len(nodes) - 1}/class":
    fail(f"a fault in the last node answered {status}: {problem}")
print(f"parse alone ({len(last_bad_body) // 1024} kB body, fault in the last node, 400): server VmHWM "
      f"{hwm_p0} → {hwm_p1} kB (peak +{hwm_p1 - hwm_p0} kB)")
del last_bad, last_bad_body

rss0, hwm0 = status_kb("VmRSS"), status_kb("VmHWM")
t0 = time.monotonic()
status, _, answer = call("POST", "/v1/maps/big/import", raw=body)
took = time.monotonic() - t0
rss1, hwm1 = status_kb("VmRSS"), status_kb("VmHWM")
if status != 200:
    fail(f"the {len(body)}-byte import answered {status}: {answer}")
if answer["imported_nodes"] != len(nodes) or answer["imported_edges"] != len(edges) or answer["rule_edges"] != 0:
    fail(f"import answer {({k: v for k, v in answer.items() if k != 'id_map'})}, want {len(nodes)} nodes, "
         f"{len(edges)} edges")
_, _, info = call("GET", "/v1/maps/big")
if info["nodes"] != len(nodes) or info["edges"] != len(edges):
    fail(f"the map holds {info['nodes']} nodes / {info['edges']} edges after the import")
ok(f"{len(body) / 2**20:.1f} MB import in {took:.1f} s: {len(nodes)} nodes, {len(edges)} edges, "
   f"revision {answer['revision']}")
print(f"server VmHWM {hwm0} → {hwm1} kB (peak +{hwm1 - hwm0} kB), VmRSS {rss0} → {rss1} kB, "
      f"body {len(body) // 1024} kB")

# Faults deep inside: each refused, naming where, changing nothing.
_, _, before = call("GET", "/v1/maps/big")
bad_at = len(nodes) * 2 // 3
bad = json.loads(body)
bad["nodes"][bad_at]["class"] = 7
bad_body = json.dumps(bad, sort_keys=True).encode()
bad_edge = json.loads(body)
bad_edge["edges"][len(edges) - 5]["j"] = len(nodes) + 99
cases = [(bad_body, f"/nodes/{bad_at}/class"),
         (json.dumps(bad_edge, sort_keys=True).encode(), f"/edges/{len(edges) - 5}/j"),
         (body[:len(body) - 1000], "")]
for raw, field in cases:
    t0 = time.monotonic()
    status, ctype, problem = call("POST", "/v1/maps/big/import", raw=raw)
    took = time.monotonic() - t0
    if status != 400 or not ctype.startswith("application/problem+json") or problem.get("status") != 400:
        fail(f"a bad {len(raw)}-byte import answered {status} {ctype}: {problem}")
    if problem.get("field", "") != field:
        fail(f"the problem names {problem.get('field')!r}, want {field!r}: {problem}")
    if field == "" and "not valid JSON" not in problem.get("detail", ""):
        fail(f"a cut-short body must be refused as invalid JSON: {problem}")
    ok(f"bad {len(raw)}-byte import: 400 problem+json in {took:.1f} s, field {field!r}: {problem['detail']}")
_, _, after = call("GET", "/v1/maps/big")
if (after["nodes"], after["edges"], after["revision"]) != (before["nodes"], before["edges"], before["revision"]):
    fail(f"a refused import changed the map: {before} → {after}")
ok(f"the refused imports changed nothing (revision {after['revision']}, {after['nodes']} nodes)")



# --- Parsed as it streams (raw socket: urllib sends the body whole first) ---
host, port = BASE.split("//")[1].split(":")
port = int(port)


def send_partial(path, headers, body_part, wait_s=10):
    """Sends the header and `body_part` only, then waits for an answer."""
    sock = socket.create_connection((host, port), timeout=wait_s)
    head = f"POST {path} HTTP/1.1\r\nHost: {host}\r\n" + "".join(f"{k}: {v}\r\n" for k, v in headers.items()) + "\r\n"
    sock.sendall(head.encode())
    interim = b""
    if body_part:
        sock.sendall(body_part)
    data = b""
    t0 = time.monotonic()
    try:
        while b"\r\n\r\n" not in data or len(data) < data.index(b"\r\n\r\n") + 4 + int(
                re.search(rb"(?i)content-length: *(\d+)", data).group(1) if re.search(rb"(?i)content-length: *(\d+)", data) else 0):
            chunk = sock.recv(65536)
            if not chunk:
                break
            data += chunk
            if data.startswith(b"HTTP/1.1 100"):
                end = data.index(b"\r\n\r\n") + 4 if b"\r\n\r\n" in data else None
                if end is None:
                    continue
                interim, data = data[:end], data[end:]
    except socket.timeout:
        fail(f"no answer within {wait_s} s after {len(body_part)} body bytes: {data[:200]!r}")
    took = time.monotonic() - t0
    sock.close()
    head_end = data.index(b"\r\n\r\n")
    status_line = data[:data.index(b"\r\n")].decode()
    return int(status_line.split()[1]), interim, json.loads(data[head_end + 4:]), took


_, _, before = call("GET", "/v1/maps/big")
bad_pos = body.index(b'}, {"', 512 * 1024) + 1  # the comma between two records
broken = body[:bad_pos] + b"#" + body[bad_pos + 1:]
sent = broken[:1024 * 1024]
status, _, problem, took = send_partial("/v1/maps/big/import",
                                        {"Content-Type": "application/json", "Content-Length": str(len(broken))}, sent)
if status != 400 or "not valid JSON" not in problem.get("detail", ""):
    fail(f"a syntax error {bad_pos} bytes into a {len(broken)}-byte body answered {status}: {problem}")
at = int(re.search(r"at byte (\d+)", problem["detail"]).group(1))
if at != bad_pos:
    fail(f"the problem names byte {at}, the bad byte is {bad_pos}: {problem}")
ok(f"syntax error at byte {bad_pos}: 400 after {len(sent) // 1024} kB of the announced {len(broken) // 1024} kB "
   f"({took:.2f} s): parsed as it streams — {problem['detail']}")

status, _, problem, took = send_partial("/v1/maps/nosuchmap/import",
                                        {"Content-Type": "application/json", "Content-Length": str(len(body))}, b"")
if status != 404:
    fail(f"an import into an unknown map, before any body byte, answered {status}: {problem}")
ok(f"unknown map: 404 before any of the {len(body) // 1024} kB announced was sent ({took:.2f} s)")

status, interim, problem, took = send_partial(
    "/v1/maps/big/import",
    {"Content-Type": "text/csv", "Content-Length": str(len(body)), "Expect": "100-continue"}, b"")
if status != 415 or interim:
    fail(f"a text/csv import with Expect: 100-continue answered {status} (interim {interim!r}): {problem}")
ok(f"wrong content type with Expect: 100-continue: 415 and no 100 Continue ({took:.2f} s)")

_, _, after = call("GET", "/v1/maps/big")
if (after["nodes"], after["edges"], after["revision"]) != (before["nodes"], before["edges"], before["revision"]):
    fail(f"a refused streamed import changed the map: {before} → {after}")
ok("the refused streamed imports changed nothing")
