"""Data exchange and operations against the real server (issue 7): export
GraphML and read it with networkx (classes equal, every d_ij within 1 mm of
the JSON export); the JSON export is deterministic; import it into a second
map and localize the same windows on both (same anchor through the id
mapping, pose within 1 cm); /metrics parses as Prometheus text and its
counters move as frames arrive; stats agree with the map; a snapshot is a
valid map file (sqlite3 PRAGMA integrity_check = ok).

usage: exchange_check.py BASE_URL DATASET_DIR WORK_DIR
"""
import hashlib
import json
import math
import re
import subprocess
import sys
import time
import urllib.error
import urllib.request

import networkx as nx

BASE, DATA, WORK = sys.argv[1], sys.argv[2], sys.argv[3]


def fail(msg):
    print("FAIL:", msg)
    sys.exit(1)


def ok(msg):
    print("ok:", msg)


def call(method, path, body=None, expect=None, raw=False):
    data = None if body is None else (body if isinstance(body, bytes) else json.dumps(body).encode())
    req = urllib.request.Request(BASE + path, data=data, method=method)
    if data is not None:
        req.add_header("content-type", "application/json")
    try:
        with urllib.request.urlopen(req, timeout=120) as r:
            status, text, ctype = r.status, r.read(), r.headers.get("content-type", "")
    except urllib.error.HTTPError as e:
        status, text, ctype = e.code, e.read(), e.headers.get("content-type", "")
    if expect is not None and status != expect:
        fail(f"{method} {path}: want {expect}, got {status}: {text[:400]!r}")
    if raw:
        return status, text, ctype
    return status, (json.loads(text) if text else None)


def load(name):
    with open(f"{DATA}/{name}") as f:
        return [json.loads(line) for line in f if line.strip()]


# --- Prometheus text exposition (format 0.0.4), a small strict parser -------
SAMPLE = re.compile(r'^([a-zA-Z_:][a-zA-Z0-9_:]*)(\{(.*)\})?\s+(\S+)(\s+-?\d+)?$')
LABEL = re.compile(r'\s*([a-zA-Z_][a-zA-Z0-9_]*)="((?:[^"\\]|\\.)*)"\s*(,|$)')


def parse_prometheus(text):
    """Returns {(name, frozenset(labels)): value} and {family: type}; fails on any malformed line."""
    samples, types = {}, {}
    for n, line in enumerate(text.split("\n"), 1):
        if not line.strip():
            continue
        if line.startswith("#"):
            parts = line.split(None, 3)
            if len(parts) >= 3 and parts[1] == "TYPE":
                if len(parts) != 4 or parts[3] not in ("counter", "gauge", "histogram", "summary", "untyped"):
                    fail(f"/metrics line {n}: bad TYPE line {line!r}")
                types[parts[2]] = parts[3]
            continue
        m = SAMPLE.match(line)
        if not m:
            fail(f"/metrics line {n}: not a sample: {line!r}")
        name, _, labels_text, value = m.group(1), m.group(2), m.group(3), m.group(4)
        labels = {}
        pos = 0
        while labels_text and pos < len(labels_text):
            lm = LABEL.match(labels_text, pos)
            if not lm:
                fail(f"/metrics line {n}: bad labels {labels_text!r}")
            labels[lm.group(1)] = lm.group(2)
            pos = lm.end()
        try:
            v = float(value)
        except ValueError:
            fail(f"/metrics line {n}: bad value {value!r}")
        family = re.sub(r"_(bucket|sum|count)$", "", name)
        if name not in types and family not in types:
            fail(f"/metrics line {n}: sample {name} has no TYPE line")
        samples[(name, frozenset(labels.items()))] = v
    # Histogram buckets are cumulative and end with le="+Inf" equal to _count.
    for (name, labels), v in samples.items():
        if name.endswith("_bucket") and dict(labels).get("le") == "+Inf":
            rest = frozenset((k, x) for k, x in labels if k != "le")
            if samples.get((name[:-7] + "_count", rest)) != v:
                fail(f"/metrics: {name} +Inf bucket != _count")
    return samples, types


def metric(samples, name, **labels):
    return samples.get((name, frozenset(labels.items())))


def scrape():
    status, text, ctype = call("GET", "/metrics", expect=200, raw=True)
    if not ctype.startswith("text/plain"):
        fail(f"/metrics content type {ctype}")
    return parse_prometheus(text.decode())


world = json.load(open(f"{DATA}/world.json"))
frames = load("LH0.frames.jsonl")
classes = {"landmark_classes": world["landmark_classes"], "dynamic_classes": world["dynamic_classes"]}
# The OpenAPI document's examples, posted verbatim: its map example creates
# "hall" (the hallway's classes), its frame example goes to a side map, its
# import example seeds another.
_, doc = call("GET", "/openapi.json", expect=200)
paths = doc["paths"]
example = lambda p, m: paths[p][m]["requestBody"]["content"]["application/json"]["example"]
map_example = example("/v1/maps", "post")
if map_example["name"] != "hall" or map_example["landmark_classes"] != world["landmark_classes"]:
    fail("the OpenAPI map example is not the hallway's map")
call("POST", "/v1/maps", map_example, expect=201)
call("POST", "/v1/maps", {"name": "copy", **classes}, expect=201)
call("POST", "/v1/maps", {"name": "examples", **classes}, expect=201)
_, answer = call("POST", "/v1/maps/examples/frames", example("/v1/maps/{map}/frames", "post"), expect=200)
_, loc = call("POST", "/v1/maps/examples/localize", example("/v1/maps/{map}/localize", "post"), expect=200)
_, seeded = call("POST", "/v1/maps/examples/import", example("/v1/maps/{map}/import", "post"), expect=200)
ok(f"OpenAPI examples posted verbatim: map created, frame answered {answer['state']}, localize answered "
   f"{loc['status']}, import added {seeded['imported_nodes']} nodes and {seeded['rule_edges']} rule edges")

samples, types = scrape()
if types.get("oltsm_frames_received_total") != "counter":
    fail("/metrics has no counter oltsm_frames_received_total (the frame hooks of api/metrics.h are not wired "
         "into App::PostFrames yet)")
received0 = metric(samples, "oltsm_frames_received_total", map="hall") or 0.0
# The I/O threads' event-loop probe (server/loop_probe.h) runs from the start:
# its handler is never early, so the last second's longest lag is above 0.
if types.get("oltsm_io_loop_lag_seconds") != "gauge" or types.get("oltsm_io_loop_lag_max_seconds") != "gauge":
    fail("/metrics has no gauges oltsm_io_loop_lag_seconds / oltsm_io_loop_lag_max_seconds")
lag_max = metric(samples, "oltsm_io_loop_lag_max_seconds")
if not lag_max or lag_max <= 0 or lag_max > 5:
    fail(f"/metrics oltsm_io_loop_lag_max_seconds = {lag_max}: the event-loop probe is not running")
ok(f"event-loop lag on /metrics: {metric(samples, 'oltsm_io_loop_lag_seconds') * 1000:.3f} ms (0.75 quantile), "
   f"{lag_max * 1000:.3f} ms (max over 1 s)")
for start in range(0, len(frames), 8):
    batch = frames[start:start + 8]
    body = json.dumps({"frames": batch}).encode()
    if len(body) >= 64 * 1024:
        fail(f"batch at {start} is {len(body)} bytes")
    call("POST", "/v1/maps/hall/frames", body, expect=200)
    if start == 80:
        mid, _ = scrape()
        got = (metric(mid, "oltsm_frames_received_total", map="hall") or 0) - received0
        if got != 88:
            fail(f"oltsm_frames_received_total moved by {got} after 88 frames")
call("POST", "/v1/maps/hall/frames", {"frames": frames[:8]}, expect=200)  # 8 duplicates
samples, _ = scrape()
received = metric(samples, "oltsm_frames_received_total", map="hall") - received0
dups = metric(samples, "oltsm_frames_duplicate_total", map="hall") or 0
applied = metric(samples, "oltsm_frames_applied_total", map="hall") or 0
if received != len(frames) + 8 or dups != 8 or applied != len(frames):
    fail(f"frame counters: received {received}, applied {applied}, duplicates {dups}; pushed {len(frames)} + 8 repeats")
_, info = call("GET", "/v1/maps/hall", expect=200)
if metric(samples, "oltsm_map_revision", map="hall") != info["revision"]:
    fail("oltsm_map_revision differs from the map's revision")
lat = metric(samples, "oltsm_http_request_duration_seconds_count", route="/v1/maps/{map}/frames", method="POST",
             map="hall", code="2xx")
if not lat or lat < len(frames) // 8:
    fail(f"latency histogram of the frames route counted {lat}")
# Every request that committed frames is timed, each of its five stages once.
stage_counts = {st: metric(samples, "oltsm_frame_stage_seconds_count", map="hall", stage=st)
                for st in ("queue", "map", "write", "sync", "ack")}
if len(set(stage_counts.values())) != 1 or not stage_counts["queue"] or stage_counts["queue"] < len(frames) // 8 \
        or stage_counts["queue"] > lat:
    fail(f"oltsm_frame_stage_seconds_count by stage {stage_counts}, want one count in "
         f"[{len(frames) // 8}, {lat:.0f}] (the frames route's answers)")
ok(f"/metrics parses ({len(samples)} samples); counters moved: received {received:.0f}, applied {applied:.0f}, "
   f"duplicates {dups:.0f}; frames-route latency count {lat:.0f}")

# --- export: deterministic JSON, GraphML read by networkx ------------------
_, ej_bytes, ctype = call("GET", "/v1/maps/hall/export?format=json", expect=200, raw=True)
_, ej_again, _ = call("GET", "/v1/maps/hall/export", expect=200, raw=True)
if hashlib.sha256(ej_bytes).hexdigest() != hashlib.sha256(ej_again).hexdigest():
    fail("two exports of the same map differ")
export = json.loads(ej_bytes)
if len(export["nodes"]) != info["nodes"] or len(export["edges"]) != info["edges"]:
    fail(f"export has {len(export['nodes'])} nodes / {len(export['edges'])} edges, map {info['nodes']} / {info['edges']}")
ok(f"JSON export deterministic ({len(ej_bytes)} bytes, sha256 {hashlib.sha256(ej_bytes).hexdigest()[:12]}), "
   f"{len(export['nodes'])} nodes, {len(export['edges'])} edges, {len(export['components'])} components")

_, gml, ctype = call("GET", "/v1/maps/hall/export?format=graphml", expect=200, raw=True)
with open(f"{WORK}/hall.graphml", "wb") as f:
    f.write(gml)
G = nx.read_graphml(f"{WORK}/hall.graphml")
if G.number_of_nodes() != len(export["nodes"]) or G.number_of_edges() != len(export["edges"]):
    fail(f"networkx read {G.number_of_nodes()} nodes / {G.number_of_edges()} edges")
for n in export["nodes"]:
    if G.nodes[f"n{n['id']}"]["class"] != n["class"]:
        fail(f"node {n['id']}: GraphML class {G.nodes['n' + str(n['id'])]['class']} != {n['class']}")
worst = 0.0
for e in export["edges"]:
    data = G.edges[f"n{e['i']}", f"n{e['j']}"]
    err = math.dist((data["dx"], data["dy"], data["dz"]), (e["d"]["x"], e["d"]["y"], e["d"]["z"]))
    worst = max(worst, err)
if worst > 1e-3:
    fail(f"a GraphML d_ij is {worst} m off the JSON export")
ok(f"GraphML read by networkx {nx.__version__}: classes equal, worst d_ij difference {worst:.2e} m")

status, _ = call("GET", "/v1/maps/hall/export?format=geojson")
if status != 409:
    fail(f"geojson without a geo_anchor answered {status}")
ok("geojson without a geo_anchor: 409")

# --- import the export into a second map, localize the same windows on both --
_, imported = call("POST", "/v1/maps/copy/import", ej_bytes, expect=200)
id_map = {int(k): v for k, v in imported["id_map"].items()}
_, copy_info = call("GET", "/v1/maps/copy", expect=200)
if copy_info["nodes"] != info["nodes"] or copy_info["edges"] != info["edges"]:
    fail(f"imported map has {copy_info['nodes']} nodes / {copy_info['edges']} edges")
ok(f"imported into 'copy': {imported['imported_nodes']} nodes, {imported['imported_edges']} edges, "
   f"revision {imported['revision']}")
cls_a = {n["id"]: n["class"] for n in export["nodes"]}


def fit(window):
    while len(json.dumps({"frames": window})) > 60000:
        window = window[1:]
    return window


# Both maps answer from their published component frames: the original's
# were published by its export above; the copy's are dropped by the import
# and solved in the background (nice +10: on a busy machine that can take a
# while, and until then its regions are solved per query, which may pick
# another anchor among equals). Its export solves and publishes them now.
call("GET", "/v1/maps/copy/export", expect=200)
# And both match against walk indexes holding every mapped frame: the copy's
# was built by the import; the original's follows its frames on a thread of
# its own (nice +10), which on a busy machine trails them for a while.
for name in ("copy", "hall"):
    deadline = time.monotonic() + 120
    while True:
        _, state = call("GET", f"/v1/maps/{name}", expect=200)
        if not isinstance(state.get("index_current"), bool):
            fail(f"GET /v1/maps/{name} without index_current: {state}")
        if state["index_current"]:
            break
        if time.monotonic() > deadline:
            fail(f"the walk index of '{name}' still trails its frames after 120 s")
        time.sleep(0.05)
q_frames = load("LH1.frames.jsonl")
compared = localized = 0
for end in range(60, len(q_frames), 120):
    window = fit(q_frames[end - 45:end:3])
    for f in window:
        f["robot_id"] = "probe"
    body = {"frames": window, "compass_heading_deg": window[-1]["compass_heading_deg"]}
    _, a = call("POST", "/v1/maps/hall/localize", body, expect=200)
    _, b = call("POST", "/v1/maps/copy/localize", body, expect=200)
    compared += 1
    if a["status"] != b["status"]:
        fail(f"window ending {end}: {a['status']} on the original, {b['status']} on the copy")
    if a["status"] != "localized":
        continue
    localized += 1
    anchor_a, anchor_b = a["anchor"]["node"], b["anchor"]["node"]
    if id_map.get(anchor_a) != anchor_b:
        fail(f"window ending {end}: anchor {anchor_a} ({cls_a[anchor_a]}) maps to {id_map.get(anchor_a)}, copy says {anchor_b}")
    pa = a["pose"]["pose"]["pose"]["position"]
    pb = b["pose"]["pose"]["pose"]["position"]
    comp_a = int(a["pose"]["header"]["frame_id"].rsplit("/c", 1)[1])
    comp_b = int(b["pose"]["header"]["frame_id"].rsplit("/c", 1)[1])
    if id_map.get(comp_a) != comp_b:
        fail(f"window ending {end}: component c{comp_a} maps to c{id_map.get(comp_a)}, copy says c{comp_b}")
    d = math.dist((pa["x"], pa["y"], pa["z"]), (pb["x"], pb["y"], pb["z"]))
    ra, rb = a["anchor"]["anchor_p_robot"], b["anchor"]["anchor_p_robot"]
    d2 = math.dist((ra["x"], ra["y"], ra["z"]), (rb["x"], rb["y"], rb["z"]))
    if d > 0.01 or d2 > 0.01:
        fail(f"window ending {end}: poses differ by {d:.4f} m (component frame), {d2:.4f} m (from the anchor)")
if localized == 0:
    fail(f"no window of {compared} localized on the original map: nothing compared")
ok(f"localize {compared} LH1 windows on both maps: same status everywhere, {localized} localized with the same "
   f"anchor (through the id map) and poses within 1 cm")
samples, _ = scrape()
loc = metric(samples, "oltsm_localizations_total", map="hall", status="localized")
if loc is None or loc < localized:
    fail(f"oltsm_localizations_total{{map=hall,status=localized}} is {loc}, want ≥ {localized}")
ok(f"localizations counted: {loc:.0f} localized on 'hall'")
for stage in ("queued", "compute"):
    n = metric(samples, "oltsm_localization_stage_seconds_count", map="hall", stage=stage)
    if n is None or n < loc:
        fail(f"oltsm_localization_stage_seconds_count{{map=hall,stage={stage}}} is {n}, want ≥ {loc}")
ok("localization stages timed: queued and compute observed for every answer")

# --- stats and snapshot -----------------------------------------------------
_, stats = call("GET", "/v1/maps/hall/stats", expect=200)
by_class = sum(sum(v.values()) for v in stats["nodes_by_class"].values())
if stats["nodes"] != info["nodes"] or by_class != info["nodes"] or stats["revision"] != info["revision"]:
    fail(f"stats {stats} disagree with the map {info}")
if stats["file_bytes"] <= 0 or stats["robots"] < 1:
    fail(f"stats: {stats}")
ok(f"stats: {stats['nodes']} nodes in {len(stats['nodes_by_class'])} classes, file {stats['file_bytes']} B, "
   f"WAL {stats['wal_bytes']} B, revision {stats['revision']}")
_, snap = call("POST", "/v1/maps/hall/snapshot", expect=201)
check = subprocess.run(["sqlite3", snap["path"], "PRAGMA integrity_check"], capture_output=True, text=True)
if check.returncode != 0 or check.stdout.strip() != "ok":
    fail(f"integrity_check of {snap['path']}: {check.stdout} {check.stderr}")
nodes_in_file = subprocess.run(["sqlite3", snap["path"], "SELECT count(*) FROM nodes"], capture_output=True, text=True)
ok(f"snapshot {snap['path']} ({snap['bytes']} B, revision {snap['revision']}): integrity_check ok"
   + (f", {nodes_in_file.stdout.strip()} node rows" if nodes_in_file.returncode == 0 else ""))
