"""Pre-loads a map with a session's frames, 8 per POST (bench_load.sh: the
large map for localization under ingest). usage: BASE MAP FRAMES TOKEN [MAX]"""
import json
import sys
import time
import urllib.request

base, name, path, token = sys.argv[1:5]
limit = int(sys.argv[5]) if len(sys.argv) > 5 else 0
frames = [line for line in open(path) if line.strip()]
if limit > 0:
    frames = frames[:limit]
t0 = time.monotonic()
for start in range(0, len(frames), 8):
    body = ('{"frames":[' + ",".join(f.strip() for f in frames[start:start + 8]) + "]}").encode()
    req = urllib.request.Request(f"{base}/v1/maps/{name}/frames", data=body, method="POST")
    req.add_header("content-type", "application/json")
    req.add_header("authorization", f"Bearer {token}")
    with urllib.request.urlopen(req, timeout=120) as r:
        r.read()
with urllib.request.urlopen(urllib.request.Request(f"{base}/v1/maps/{name}",
                                                   headers={"authorization": f"Bearer {token}"})) as r:
    info = json.loads(r.read())
print(f"prefill: {len(frames)} frames in {time.monotonic() - t0:.0f} s: {info['nodes']} nodes, {info['edges']} edges",
      flush=True)
