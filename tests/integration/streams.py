"""WebSocket streams against the real server (issue 7), with a real
WebSocket client (Debian's python3-websockets): stream a session and get
every answer in order; an invalid frame mid-stream is answered and the stream
goes on; oversize and invalid UTF-8 close with 1009 / 1007; a frame of
another robot closes 1008; an events subscriber sees nodes appear with
increasing revisions; a subscriber that stops reading costs the server
little memory (its resync and close are shown by streams_resync.py, on a
server with a small queue).

usage: streams.py HOST:PORT DATASET_DIR SERVER_PID
"""
import asyncio
import json
import os
import sys
import urllib.request

import websockets

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from fleet_lib import proc_status_kb  # noqa: E402

HOSTPORT, DATA, PID = sys.argv[1], sys.argv[2], int(sys.argv[3])
BASE = "http://" + HOSTPORT
WS = "ws://" + HOSTPORT


def fail(msg):
    print("FAIL:", msg)
    sys.exit(1)


def ok(msg):
    print("ok:", msg)


def post(path, body):
    req = urllib.request.Request(BASE + path, data=json.dumps(body).encode(), method="POST")
    req.add_header("content-type", "application/json")
    with urllib.request.urlopen(req, timeout=30) as r:
        return json.loads(r.read())


def rss_kb():
    return proc_status_kb(PID, "VmRSS")


frames = [json.loads(l) for l in open(f"{DATA}/LH0.frames.jsonl") if l.strip()]
world = json.load(open(f"{DATA}/world.json"))
post("/v1/maps", {"name": "hall", "landmark_classes": world["landmark_classes"],
                  "dynamic_classes": world["dynamic_classes"]})
robot = frames[0]["robot_id"]


async def close_code(ws):
    try:
        while True:
            await asyncio.wait_for(ws.recv(), 10)
    except websockets.ConnectionClosed as e:
        return e.code, e.reason


async def main():
    events = []

    async def listen():
        async with websockets.connect(f"{WS}/v1/maps/hall/events", max_size=2**22) as ev:
            try:
                while True:
                    events.append(json.loads(await ev.recv()))
            except websockets.ConnectionClosed:
                pass

    listener = asyncio.create_task(listen())
    # A subscriber that never reads: its queue fills and it is dropped.
    lazy = await websockets.connect(f"{WS}/v1/maps/hall/events", max_size=2**22, max_queue=1,
                                    read_limit=2**10)
    lazy.transport.pause_reading()
    await asyncio.sleep(0.3)
    rss_before = rss_kb()

    async with websockets.connect(f"{WS}/v1/maps/hall/stream?robot={robot}", max_size=2**22) as ws:
        bad_at = 150
        # What goes out: the session with one invalid frame after bad_at.
        # A robot keeps at most 8 frames unanswered (the map writer answers
        # 503 beyond its own queue: docs/MAPPING.md).
        bad = dict(frames[bad_at])
        bad["seq"] = frames[bad_at]["seq"] + 100000
        bad["detections"] = {"header": frames[bad_at]["detections"]["header"],
                             "detections": [{"results": [{"hypothesis": {"class_id": "door", "score": 7}}],
                                             "bbox": {"center": {"position": {"x": 0, "y": 0, "z": 2}}}}]}
        outgoing = frames[:bad_at + 1] + [bad] + frames[bad_at + 1:400]
        sent = 0
        answers = []
        while len(answers) < len(outgoing):
            while sent < len(outgoing) and sent - len(answers) < 8:
                await ws.send(json.dumps(outgoing[sent]))
                sent += 1
            answers.append(json.loads(await asyncio.wait_for(ws.recv(), 60)))
        seqs = [a.get("seq") for a in answers]
        problems = [a for a in answers if a.get("type_of_answer") == "problem"]
        good = [a for a in answers if "state" in a]
        if len(problems) != 1 or problems[0].get("seq") != frames[bad_at]["seq"] + 100000:
            fail(f"the invalid frame must get exactly one problem answer with its seq: {problems}")
        if "score" not in problems[0].get("field", ""):
            fail(f"the problem must name the field: {problems[0]}")
        expected = [f["seq"] for f in frames[:bad_at + 1]] + [frames[bad_at]["seq"] + 100000] + \
                   [f["seq"] for f in frames[bad_at + 1:400]]
        if seqs != expected:
            fail("answers out of order")
        if len(good) != 400 or any(a["duplicate"] for a in good):
            fail("every valid frame must be answered once, not duplicate")
        ok(f"streamed 400 frames + 1 invalid: 401 answers in order, the invalid one answered with its field")
        # The stream is still open and idempotent.
        await ws.send(json.dumps(frames[10]))
        again = json.loads(await asyncio.wait_for(ws.recv(), 10))
        if not again.get("duplicate"):
            fail(f"re-sent frame not duplicate: {again}")
        ok("the stream goes on after the invalid frame; a re-sent frame is duplicate: true")

    await asyncio.sleep(1.5)
    lazy_closed = lazy.closed or lazy.close_code is not None
    rss_after = rss_kb()

    # Protocol faults.
    async with websockets.connect(f"{WS}/v1/maps/hall/stream?robot={robot}", max_size=2**22) as ws:
        await ws.send("x" * (70 * 1024))
        code, _ = await close_code(ws)
        if code != 1009:
            fail(f"oversize: want 1009, got {code}")
    async with websockets.connect(f"{WS}/v1/maps/hall/stream?robot={robot}", max_size=2**22) as ws:
        await ws.send("{not json")
        code, _ = await close_code(ws)
        if code != 1007:
            fail(f"unparseable JSON: want 1007, got {code}")
    async with websockets.connect(f"{WS}/v1/maps/hall/stream?robot={robot}", max_size=2**22) as ws:
        other = dict(frames[0])
        other["robot_id"] = "someone-else"
        await ws.send(json.dumps(other))
        code, _ = await close_code(ws)
        if code != 1008:
            fail(f"another robot's frame: want 1008, got {code}")
    ok("oversize → 1009, unparseable JSON → 1007, another robot's frame → 1008")

    listener.cancel()
    added = [e for e in events if e["type"] == "node_added"]
    revs = [e["revision"] for e in events if "revision" in e]
    if not added:
        fail("no node_added events")
    if revs != sorted(revs):
        fail("event revisions decrease")
    ok(f"events: {len(added)} node_added, revisions non-decreasing ({revs[0]}..{revs[-1]})")

    # The lazy subscriber: the server cannot have buffered everything for it.
    await lazy.close()
    if rss_after - rss_before > 200 * 1024:
        fail(f"server RSS grew by {rss_after - rss_before} KB while a subscriber did not read")
    ok(f"a subscriber that stops reading: server RSS {rss_before} → {rss_after} KB (dropped: {lazy_closed})")


asyncio.run(main())
