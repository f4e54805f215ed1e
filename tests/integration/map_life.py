"""The life of a map against the real server (issue 6): create, push a
generated session's frames, read nodes by class and neighbours, localize a
window from another pass and get LOCALIZED near the true place, resume a
session from it, check idempotency, delete.

usage: map_life.py BASE_URL DATASET_DIR
"""
import json
import math
import sys
import urllib.error
import urllib.request

BASE, DATA = sys.argv[1], sys.argv[2]


def call(method, path, body=None, expect=None):
    data = None if body is None else json.dumps(body).encode()
    req = urllib.request.Request(BASE + path, data=data, method=method)
    if data is not None:
        req.add_header("content-type", "application/json")
    try:
        with urllib.request.urlopen(req, timeout=60) as r:
            status, text = r.status, r.read().decode()
    except urllib.error.HTTPError as e:
        status, text = e.code, e.read().decode()
    if expect is not None and status != expect:
        fail(f"{method} {path}: want {expect}, got {status}: {text[:400]}")
    return status, (json.loads(text) if text else None)


def fail(msg):
    print("FAIL:", msg)
    sys.exit(1)


def ok(msg):
    print("ok:", msg)


def load(name):
    with open(f"{DATA}/{name}") as f:
        return [json.loads(line) for line in f if line.strip()]


world = json.load(open(f"{DATA}/world.json"))
objects = {o["id"]: o for o in world["objects"]}
frames = load("LH0.frames.jsonl")
truth = load("LH0.truth.jsonl")

call("POST", "/v1/maps", {"name": "hall", "landmark_classes": world["landmark_classes"],
                          "dynamic_classes": world["dynamic_classes"]}, expect=201)
ok("map created")

# Push the base session in batches of 8 (a request body stays under 64 KB); remember which true object each
# associated node came from (for scoring only).
node_objects = {}
answers = []
for start in range(0, len(frames), 8):
    batch = frames[start:start + 8]
    _, out = call("POST", "/v1/maps/hall/frames", {"frames": batch}, expect=200)
    if len(out["frames"]) != len(batch):
        fail("one answer per frame expected")
    for k, ans in enumerate(out["frames"]):
        answers.append(ans)
        dets = truth[start + k]["detections"]
        for a in ans.get("associations", []):
            obj = dets[a["detection"]]["object_id"]
            if obj is not None:
                node_objects.setdefault(a["node"], {}).setdefault(obj, 0)
                node_objects[a["node"]][obj] += 1
tracking = sum(1 for a in answers if a["state"] == "tracking")
merges = sum(len(a.get("merged", [])) for a in answers)
states = {}
for a in answers:
    states[a["state"]] = states.get(a["state"], 0) + 1
print("merges", merges, "states", states)
_, info = call("GET", "/v1/maps/hall", expect=200)
ok(f"{len(frames)} frames pushed: {info['nodes']} nodes, {info['edges']} edges, revision {info['revision']}, "
   f"{tracking} answers tracking")
if info["nodes"] < 10 or tracking < len(frames) // 2:
    fail("mapping produced too little")
if not all("pose" in a for a in answers if a["state"] == "tracking"):
    fail("a TRACKING answer without a pose")

# Idempotency: re-sending answered frames changes nothing.
_, again = call("POST", "/v1/maps/hall/frames", {"frames": frames[100:104]}, expect=200)
if not all(a["duplicate"] for a in again["frames"]):
    fail("re-sent frames not marked duplicate")
_, info2 = call("GET", "/v1/maps/hall", expect=200)
if info2["revision"] != info["revision"] or info2["nodes"] != info["nodes"]:
    fail("duplicates changed the map")
ok("re-sent frames answered duplicate: true, revision unchanged")

# Nodes by class, paged; neighbours.
_, page = call("GET", "/v1/maps/hall/nodes?class=door&limit=3", expect=200)
if len(page["nodes"]) != 3 or any(n["class"] != "door" for n in page["nodes"]) or "next_page_token" not in page:
    fail(f"nodes by class: {page}")
_, page2 = call("GET", f"/v1/maps/hall/nodes?class=door&limit=3&page_token={page['next_page_token']}", expect=200)
if {n["id"] for n in page["nodes"]} & {n["id"] for n in page2["nodes"]}:
    fail("pages overlap")
nid = page["nodes"][0]["id"]
_, nb = call("GET", f"/v1/maps/hall/nodes/{nid}/neighbors?depth=2", expect=200)
if len(nb["nodes"]) < 2 or not nb["edges"]:
    fail(f"neighbours of {nid}: {nb}")
ok(f"nodes by class paged; node {nid} has {len(nb['nodes']) - 1} nodes within 2 hops")


def fit(window):
    """Drops the oldest frames until the request body fits in 60 KB."""
    while len(json.dumps({"frames": window})) > 60000:
        window = window[1:]
    return window


def true_position(node):
    votes = node_objects.get(node)
    if not votes:
        return None
    obj = objects[max(votes, key=votes.get)]
    return obj["position"]


# Localize windows of the viewpoint session (reverse direction, other lane).
q_frames = load("LH1.frames.jsonl")
q_truth = load("LH1.truth.jsonl")


def localize_window(end):
    """Localizes the LH1 window ending at frame `end`: every 3rd frame of the
    last ~4.5 s (it fits in 64 KB), sent as a fresh robot that localization
    writes nothing for."""
    window = fit(q_frames[end - 45:end:3])
    for f in window:
        f["robot_id"] = "probe"
    _, res = call("POST", "/v1/maps/hall/localize",
                  {"frames": window, "compass_heading_deg": window[-1]["compass_heading_deg"]}, expect=200)
    return res


good = wrong = tried = 0
for end in range(60, len(q_frames), 120):
    res = localize_window(end)
    tried += 1
    t = res.get("timing", {})
    if not (all(isinstance(t.get(k), (int, float)) for k in ("queued_ms", "parse_ms", "compute_ms"))
            and t["queued_ms"] >= 0 and t["parse_ms"] > 0 and t["compute_ms"] > 0):
        fail(f"localize answer without its server timing: {t}")
    if res["status"] != "localized":
        continue
    anchor = res["anchor"]["node"]
    p = true_position(anchor)
    if p is None:
        continue
    est = [p[k] + res["anchor"]["anchor_p_robot"][k] for k in "xyz"]
    pose = q_truth[end - 1]["pose"]
    err = math.hypot(est[0] - pose["x"], est[1] - pose["y"])
    if err <= 2.0:
        good += 1
    else:
        wrong += 1
ok(f"localize LH1 windows: {good} localized within 2 m, {wrong} wrong, of {tried}")
if good == 0:
    fail("no window localized near the true place")
# Answers are placed in the component frames the export shows: after an
# export of this revision, an answer is in its frames, and its position is
# the exported position of its anchor plus anchor_p_robot.
_, exported = call("GET", "/v1/maps/hall/export", expect=200)
placed = {n["id"]: n["position"] for n in exported["nodes"]}
checked = 0
for end in range(60, len(q_frames), 120):
    res = localize_window(end)
    if res["layout_revision"] != exported["revision"] or res["revision"] != exported["revision"]:
        fail(f"answer at revision {res['revision']} in frames {res['layout_revision']}, export {exported['revision']}")
    if res["status"] != "localized":
        continue
    at = placed[res["anchor"]["node"]]
    if res["pose"]["header"]["frame_id"] != at["frame_id"]:
        fail(f"answer in {res['pose']['header']['frame_id']}, its anchor exported in {at['frame_id']}")
    pos = res["pose"]["pose"]["pose"]["position"]
    for k in "xyz":
        if abs(pos[k] - (at[k] + res["anchor"]["anchor_p_robot"][k])) > 1e-6:
            fail(f"answer {pos} is not anchor {at} + {res['anchor']['anchor_p_robot']}")
    checked += 1
if checked == 0:
    fail("no localized window to check against the export")
ok(f"{checked} answers placed in the exported frames (layout_revision = export revision)")

_, info3 = call("GET", "/v1/maps/hall", expect=200)
if info3["revision"] != info["revision"]:
    fail("localize without resume_session wrote to the map")
status, robots = call("GET", "/v1/maps/hall/robots/probe")
if status != 404:
    fail("localize created a robot")
ok("localize wrote nothing")

# Resume a session from a localization: a new robot with a new boot.
window = fit(q_frames[200:245:3])
for f in window:
    f["robot_id"] = "r2"
    f["boot_id"] = "r2-boot-1"
# Its first frames start a session (NEW), then it asks to be localized.
_, first = call("POST", "/v1/maps/hall/frames", {"frames": window[:2]}, expect=200)
_, res = call("POST", "/v1/maps/hall/localize", {"frames": window, "robot_id": "r2", "resume_session": True,
                                                 "compass_heading_deg": window[-1]["compass_heading_deg"]},
              expect=200)
if res["status"] == "localized":
    if not res.get("resumed"):
        fail(f"resume_session did not resume: {res}")
    ok("a LOCALIZED answer resumed robot r2's session")
    # Tracking again, its pose as read is in the published frames: after an
    # export, the exported position of its anchor plus anchor_p_robot.
    call("POST", "/v1/maps/hall/frames", {"frames": window[2:10]}, expect=200)
    _, exported = call("GET", "/v1/maps/hall/export", expect=200)
    placed = {n["id"]: n["position"] for n in exported["nodes"]}
    _, robot = call("GET", "/v1/maps/hall/robots/r2", expect=200)
    pose = robot.get("pose")
    if not pose:
        fail(f"a tracking robot without a pose: {robot}")
    if pose.get("layout_revision") != exported["revision"]:
        fail(f"robot pose in frames {pose.get('layout_revision')}, export {exported['revision']}")
    at = placed[pose["anchor"]["node"]]
    if pose["header"]["frame_id"] != at["frame_id"]:
        fail(f"robot pose in {pose['header']['frame_id']}, its anchor exported in {at['frame_id']}")
    for k in "xyz":
        if abs(pose["pose"]["position"][k] - (at[k] + pose["anchor"]["anchor_p_robot"][k])) > 1e-6:
            fail(f"robot pose {pose} is not its anchor {at} + anchor_p_robot")
    ok("robot r2's pose is read in the exported frames")
else:
    ok(f"resume check skipped: window answered {res['status']}")

# A new boot_id starts a new session.
f = dict(frames[10])
f["boot_id"] = "second-boot"
_, out = call("POST", "/v1/maps/hall/frames", f, expect=200)
if out["duplicate"] or not out.get("new_session"):
    fail(f"a new boot_id must start a new session: {out}")
ok("a new boot_id starts a new session")

call("DELETE", "/v1/maps/hall", expect=204)
call("GET", "/v1/maps/hall", expect=404)
ok("map deleted")
