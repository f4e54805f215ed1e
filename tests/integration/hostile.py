"""Hostile input and the access matrix against the real server (issue 6).

Hostile: >= 25 malformed or hostile requests each get the right status (a
problem+json naming the fault where the server can name it) and leave the map
unchanged: its revision and the SHA-256 of its full JSON export are equal
before and after.

Access: every route x {no token, bad token, another map's robot, operator on
a write, robot as another robot} gets the right 401/403, and no route leaks
another map's data.

usage: hostile.py HOST PORT DATASET_DIR
"""
import hashlib
import json
import socket
import sys
import urllib.error
import urllib.request

HOST, PORT, DATA = sys.argv[1], int(sys.argv[2]), sys.argv[3]
BASE = f"http://{HOST}:{PORT}"
ADMIN = "admin-token-0123456789abcdef"
OPER = "operator-token-0123456789abcd"
R1 = "robot-r1-token-0123456789abcd"
R9 = "robot-r9-token-0123456789abcd"  # granted only map "yard"


def fail(msg):
    print("FAIL:", msg)
    sys.exit(1)


def ok(msg):
    print("ok:", msg)


def call(method, path, body=None, token=ADMIN, raw=None, ctype="application/json"):
    data = raw if raw is not None else (None if body is None else json.dumps(body).encode())
    req = urllib.request.Request(BASE + path, data=data, method=method)
    if data is not None and ctype:
        req.add_header("content-type", ctype)
    if token:
        req.add_header("authorization", "Bearer " + token)
    try:
        with urllib.request.urlopen(req, timeout=30) as r:
            return r.status, r.headers, r.read()
    except urllib.error.HTTPError as e:
        return e.code, e.headers, e.read()


def raw_request(text):
    s = socket.create_connection((HOST, PORT), timeout=10)
    s.sendall(text if isinstance(text, bytes) else text.encode("latin-1"))
    data = b""
    try:
        while True:
            chunk = s.recv(65536)
            if not chunk:
                break
            data += chunk
            if b"\r\n\r\n" in data:
                head, _, rest = data.partition(b"\r\n\r\n")
                length = 0
                for line in head.split(b"\r\n"):
                    if line.lower().startswith(b"content-length:"):
                        length = int(line.split(b":")[1])
                if len(rest) >= length:
                    break
    except socket.timeout:
        pass
    s.close()
    line = data.split(b"\r\n", 1)[0].decode("latin-1")
    return int(line.split()[1]) if line.startswith("HTTP/") else 0


def fingerprint():
    status, _, body = call("GET", "/v1/maps/hall/export?format=json", token=OPER)
    if status != 200:
        fail(f"export: {status} {body[:200]}")
    _, _, info = call("GET", "/v1/maps/hall", token=OPER)
    return json.loads(info)["revision"], hashlib.sha256(body).hexdigest()


frames = [json.loads(l) for l in open(f"{DATA}/LH0.frames.jsonl") if l.strip()]
world = json.load(open(f"{DATA}/world.json"))
for name in ("hall", "yard"):
    st, _, b = call("POST", "/v1/maps", {"name": name, "landmark_classes": world["landmark_classes"],
                                         "dynamic_classes": world["dynamic_classes"]})
    if st != 201:
        fail(f"create {name}: {st} {b[:200]}")
for f in frames[:120]:
    f["robot_id"] = "r1"
for start in range(0, 120, 8):
    st, _, b = call("POST", "/v1/maps/hall/frames", {"frames": frames[start:start + 8]}, token=R1)
    if st != 200:
        fail(f"seed frames: {st} {b[:300]}")
before = fingerprint()
good = frames[120]
good["robot_id"] = "r1"


def variant(path, value):
    f = json.loads(json.dumps(good))
    node = f
    for k in path[:-1]:
        node = node[k]
    node[path[-1]] = value
    return json.dumps(f).encode()


det = ["detections", "detections", 0]
cases = [
    ("truncated JSON", "POST", "/v1/maps/hall/frames", json.dumps(good).encode()[:-7], 400),
    ("not an object", "POST", "/v1/maps/hall/frames", b"[1,2,3]", 400),
    ("seq as string", "POST", "/v1/maps/hall/frames", variant(["seq"], "17"), 400),
    ("negative seq", "POST", "/v1/maps/hall/frames", variant(["seq"], -1), 400),
    ("NaN heading", "POST", "/v1/maps/hall/frames", json.dumps(good).replace(
        str(good["compass_heading_deg"]) if False else '"compass_heading_deg":', '"compass_heading_deg":NaN,"x":').encode(), 400),
    ("infinity literal", "POST", "/v1/maps/hall/frames", b'{"seq":Infinity}', 400),
    ("huge number", "POST", "/v1/maps/hall/frames", variant(["compass_heading_deg"], 1e400) if False else
     json.dumps(good).replace('"seq":', '"seq":1e999,"y":', 1).encode(), 400),
    ("score 7", "POST", "/v1/maps/hall/frames", variant(det + ["results", 0, "hypothesis", "score"], 7), 400),
    ("empty class", "POST", "/v1/maps/hall/frames", variant(det + ["results", 0, "hypothesis", "class_id"], ""), 400),
    ("class as number", "POST", "/v1/maps/hall/frames", variant(det + ["results", 0, "hypothesis", "class_id"], 5), 400),
    ("unknown frame id", "POST", "/v1/maps/hall/frames", variant(["detections", "header", "frame_id"], "laser"), 400),
    ("non-unit quaternion", "POST", "/v1/maps/hall/frames",
     variant(["extrinsics", "transform", "rotation"], {"x": 0, "y": 0, "z": 0, "w": 5}), 400),
    ("centre 1e6 away", "POST", "/v1/maps/hall/frames",
     variant(det + ["bbox", "center", "position"], {"x": 1e6, "y": 0, "z": 1}), 400),
    ("unknown field", "POST", "/v1/maps/hall/frames", variant(["colour_of_sky"], "blue"), 400),
    ("missing stamp", "POST", "/v1/maps/hall/frames",
     json.dumps({k: v for k, v in good.items() if k != "stamp"}).encode(), 400),
    ("nanosec out of range", "POST", "/v1/maps/hall/frames", variant(["stamp", "nanosec"], 2_000_000_000), 400),
    ("huge detections array", "POST", "/v1/maps/hall/frames",
     variant(["detections", "detections"], [good["detections"]["detections"][0]] * 300) if False else
     json.dumps(dict(good, detections={"header": good["detections"]["header"], "detections": [{}] * 300})).encode(), 400),
    ("deep nesting", "POST", "/v1/maps/hall/frames", b"[" * 5000 + b"]" * 5000, 400),
    ("empty batch", "POST", "/v1/maps/hall/frames", b'{"frames":[]}', 400),
    ("batch with one bad frame", "POST", "/v1/maps/hall/frames",
     json.dumps({"frames": [good, json.loads(variant(["seq"], "x"))]}).encode(), 400),
    ("wrong content type", "POST", "/v1/maps/hall/frames", json.dumps(good).encode(), 415),
    ("unknown map", "POST", "/v1/maps/nomap/frames", json.dumps(good).encode(), 404),
    ("oversize body", "POST", "/v1/maps/hall/frames", b'{"a":"' + b"x" * 70000 + b'"}', 413),
    ("invalid UTF-8", "POST", "/v1/maps/hall/frames", b'{"robot_id":"\xff\xfe"}', 400),
    ("bad node id", "GET", "/v1/maps/hall/nodes/abc", None, 400),
    ("limit out of range", "GET", "/v1/maps/hall/nodes?limit=100000", None, 400),
    ("bad percent escape", "GET", "/v1/maps/hall/nodes?class=%zz", None, 400),
    ("localize with both inputs", "POST", "/v1/maps/hall/localize",
     json.dumps({"frames": [good], "graph": {"nodes": []}, "compass_heading_deg": 0}).encode(), 400),
    ("localize NaN position", "POST", "/v1/maps/hall/localize",
     b'{"graph":{"nodes":[{"class":"door","position":{"x":NaN,"y":0,"z":0}}]},"compass_heading_deg":0}', 400),
]
for name, method, path, body, want in cases:
    ctype = "text/plain" if name == "wrong content type" else "application/json"
    token = R1 if "frames" in path or "localize" in path else OPER
    if name == "unknown map":
        token = ADMIN  # a token not granted the map gets 403 whether or not it exists
    st, headers, resp = call(method, path, raw=body, token=token, ctype=ctype)
    if st != want:
        fail(f"{name}: want {want}, got {st}: {resp[:300]}")
    if headers.get("content-type", "") != "application/problem+json":
        fail(f"{name}: not problem+json: {headers.get('content-type')}")
raw_cases = [
    ("header over 8 KB", "GET /healthz HTTP/1.1\r\nHost: x\r\nX-Big: " + "a" * 9000 + "\r\n\r\n", 431),
    ("chunked in HTTP/1.0", "POST /v1/maps/hall/frames HTTP/1.0\r\nHost: x\r\nTransfer-Encoding: chunked\r\n"
                            "content-type: application/json\r\n\r\n2\r\n{}\r\n0\r\n\r\n", 400),
    ("TE not ending in chunked", "POST /v1/maps/hall/frames HTTP/1.1\r\nHost: x\r\nTransfer-Encoding: gzip\r\n"
                                 "\r\n", 400),
    ("CL with TE", "POST /v1/maps/hall/frames HTTP/1.1\r\nHost: x\r\nContent-Length: 2\r\n"
                   "Transfer-Encoding: chunked\r\n\r\n2\r\n{}\r\n0\r\n\r\n", 400),
    ("differing CLs", "POST /v1/maps/hall/frames HTTP/1.1\r\nHost: x\r\nContent-Length: 2\r\nContent-Length: 3\r\n"
                      "\r\n{}", 400),
]
for name, text, want in raw_cases:
    st = raw_request(text)
    if st != want:
        fail(f"{name}: want {want}, got {st}")
after = fingerprint()
if before != after:
    fail(f"hostile requests changed the map: {before} -> {after}")
ok(f"{len(cases) + len(raw_cases)} hostile requests refused with the right status; revision {before[0]} and "
   f"export SHA-256 {before[1][:12]}… unchanged")

# Access matrix.
routes = [
    ("GET", "/v1/maps", None, "read"),
    ("POST", "/v1/maps", {"name": "zzz"}, "admin"),
    ("GET", "/v1/maps/hall", None, "read"),
    ("DELETE", "/v1/maps/hall", None, "admin"),
    ("POST", "/v1/maps/hall/frames", good, "robot"),
    ("POST", "/v1/maps/hall/localize", {"graph": {"nodes": []}, "compass_heading_deg": 0}, "robot"),
    ("GET", "/v1/maps/hall/robots", None, "read"),
    ("GET", "/v1/maps/hall/robots/r1", None, "read"),
    ("GET", "/v1/maps/hall/nodes", None, "read"),
    ("GET", "/v1/maps/hall/nodes/1", None, "read"),
    ("GET", "/v1/maps/hall/nodes/1/neighbors", None, "read"),
    ("GET", "/v1/maps/hall/edges", None, "read"),
    ("GET", "/v1/maps/hall/export", None, "read"),
    ("POST", "/v1/maps/hall/import", {"nodes": []}, "admin"),
    ("POST", "/v1/maps/hall/snapshot", None, "admin"),
    ("GET", "/v1/maps/hall/stats", None, "read"),
]
checked = 0
for method, path, body, kind in routes:
    for who, token, want in [("no token", None, 401), ("bad token", "not-a-real-token-000000000", 401)]:
        st, headers, _ = call(method, path, body, token=token)
        if st != want or (want == 401 and "Bearer" not in headers.get("www-authenticate", "")):
            fail(f"{method} {path} with {who}: want {want}, got {st}")
        checked += 1
    if "/maps/hall" in path:
        st, _, resp = call(method, path, body, token=R9)  # a robot of another map
        if st != 403:
            fail(f"{method} {path} as another map's robot: want 403, got {st} {resp[:200]}")
        checked += 1
    if kind in ("admin", "robot"):
        st, _, resp = call(method, path, body, token=OPER)
        if st != 403:
            fail(f"{method} {path} as operator: want 403, got {st} {resp[:200]}")
        checked += 1
    if kind == "robot":
        other = dict(good, robot_id="r2")
        b = other if path.endswith("frames") else dict(body, robot_id="r2")
        st, _, resp = call(method, path, b, token=R1)
        if st != 403:
            fail(f"{method} {path} as another robot: want 403, got {st} {resp[:200]}")
        checked += 1
# Listing leaks no other map: r9's operator-free view and the operator grant.
st, _, resp = call("GET", "/v1/maps", token=OPER)
names = [m["name"] for m in json.loads(resp)["maps"]]
if names != ["hall"]:
    fail(f"an operator granted only hall lists {names}")
if after != fingerprint():
    fail("the access matrix changed the map")
ok(f"access matrix: {checked} route x caller checks answered 401/403; no other map listed; map unchanged")
