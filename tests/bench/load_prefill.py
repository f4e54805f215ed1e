"""Pre-loads a map with a session's frames, 8 per POST (bench_load.sh: the
large map for localization under ingest). usage: BASE MAP FRAMES TOKEN [MAX]"""
import json
import sys
import time
import urllib.error
import urllib.request

base, name, path, token = sys.argv[1:5]
limit = int(sys.argv[5]) if len(sys.argv) > 5 else 0
frames = [line for line in open(path) if line.strip()]
if limit > 0:
    frames = frames[:limit]
t0 = time.monotonic()
refused = 0
for start in range(0, len(frames), 8):
    body = ('{"frames":[' + ",".join(f.strip() for f in frames[start:start + 8]) + "]}").encode()
    req = urllib.request.Request(f"{base}/v1/maps/{name}/frames", data=body, method="POST")
    req.add_header("content-type", "application/json")
    req.add_header("authorization", f"Bearer {token}")
    while True:  # refused for now (503 past capacity, 429): sent again after retry_after_ms
        try:
            with urllib.request.urlopen(req, timeout=120) as r:
                r.read()
            break
        except urllib.error.HTTPError as e:
            if e.code not in (429, 503):
                raise
            refused += 1
            time.sleep(min(10.0, json.loads(e.read()).get("retry_after_ms", 1000) / 1000.0))
with urllib.request.urlopen(urllib.request.Request(f"{base}/v1/maps/{name}",
                                                   headers={"authorization": f"Bearer {token}"})) as r:
    info = json.loads(r.read())
print(f"prefill: {len(frames)} frames in {time.monotonic() - t0:.0f} s ({refused} requests refused and re-sent): "
      f"{info['nodes']} nodes, {info['edges']} edges",
      flush=True)
