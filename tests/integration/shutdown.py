"""SIGTERM during robot streams (issue 8): every answered frame is committed,
every stream is told (WebSocket close 1001), the server exits 0 within 5 s.

usage: shutdown.py SERVER DATA_DIR DATASET_DIR LOG
"""
import asyncio
import json
import os
import signal
import sys
import time

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from fleet_lib import StreamRobot, call, fail, load_jsonl, ok, start_server  # noqa: E402

server, data_dir, data, log = sys.argv[1:5]
world = json.load(open(f"{data}/world.json"))
sessions = ["LH0", "LH2", "LH4"]
proc, base = start_server(server, data_dir, log)
call(base, "POST", "/v1/maps", {"name": "drain", "landmark_classes": world["landmark_classes"],
                                "dynamic_classes": world["dynamic_classes"]}, expect=201)
robots = []
for s in sessions:
    frames = load_jsonl(f"{data}/{s}.frames.jsonl")[:400]
    for f in frames:
        f["robot_id"] = f"d-{s.lower()}"
    robots.append(StreamRobot(base, "drain", f"d-{s.lower()}", frames, window=8))


async def go():
    tasks = [asyncio.ensure_future(r.run()) for r in robots]
    # Signal mid-stream: once every robot has some answers, however fast the
    # server is (a fixed delay let a fast server finish every stream first).
    deadline = time.monotonic() + 30
    while time.monotonic() < deadline and any(len(r.answers) < 20 for r in robots):
        await asyncio.sleep(0.005)
    t0 = time.monotonic()
    proc.send_signal(signal.SIGTERM)
    await asyncio.gather(*tasks)
    return t0


t0 = asyncio.run(go())
try:
    rc = proc.wait(timeout=max(0.1, 5.0 - (time.monotonic() - t0)))
except Exception:
    proc.kill()
    fail("server still running 5 s after SIGTERM")
took = time.monotonic() - t0
if rc != 0:
    fail(f"server exited {rc} after SIGTERM")
answered = {r.robot_id: r.last_answered_seq() for r in robots}
codes = {r.robot_id: r.closed_code for r in robots}
ok(f"SIGTERM mid-stream: exit 0 after {took:.2f} s; last answered seqs {answered}; close codes {codes}")
if any(v is None for v in answered.values()):
    fail("a robot had no answer before the signal (the test sent too little)")
if any(r.closed_code != 1001 for r in robots):
    fail(f"streams not closed with 1001 going away: {codes}")
if all(len(r.answers) == len(r.frames) for r in robots):
    fail("every frame was answered before the signal: the test did not stop mid-stream")

# Restart: everything answered is committed.
proc, base = start_server(server, data_dir, log)
for r in robots:
    _, view = call(base, "GET", f"/v1/maps/drain/robots/{r.robot_id}", expect=200)
    if view["last_committed_seq"] < answered[r.robot_id]:
        fail(f"{r.robot_id}: committed {view['last_committed_seq']} < answered {answered[r.robot_id]}")
    frame = [f for f, a in r.answers if a.get("seq") == answered[r.robot_id]][0]
    _, again = call(base, "POST", "/v1/maps/drain/frames", frame, expect=200)
    if not again.get("duplicate"):
        fail(f"{r.robot_id}: the last answered frame re-sent is not a duplicate")
ok("after a restart every answered frame is committed (last committed seq >= last answered; re-sent = duplicate)")
proc.send_signal(signal.SIGTERM)
if proc.wait(timeout=10) != 0:
    fail("second server did not exit 0")
