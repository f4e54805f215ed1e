"""An events subscriber that stops reading (issue 7), against the real server
started with a small per-subscriber queue (--ws-queue-messages QUEUE).

The lazy subscriber connects through a socket whose SO_RCVBUF is tiny and
stops reading right after the upgrade, while a robot streams a whole session
and a second subscriber reads everything. Shown:
- the robot gets every answer, in order, and the reading subscriber every
  event (the lazy one blocks neither);
- once the lazy one reads again it finds exactly the first events the reader
  saw — fewer than were published, so the server dropped the rest instead of
  buffering them — then {"type":"resync"}, then the close 4000 "resync";
- the server's VmRSS before and after the session (printed; the growth must
  stay under 64 MB whatever was published);
- a robot that sends frames but stops reading its answers: its stream is
  closed 1008 once its queue is full (answers are never skipped), and on a
  new connection every frame it sent is answered, the committed ones
  `duplicate: true`.

usage: streams_resync.py HOST:PORT DATASET_DIR SERVER_PID QUEUE
"""
import asyncio
import json
import os
import socket
import sys

import websockets

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from fleet_lib import call, fail, ok, proc_status_kb  # noqa: E402

HOSTPORT, DATA, PID, QUEUE = sys.argv[1], sys.argv[2], int(sys.argv[3]), int(sys.argv[4])
HOST, PORT = HOSTPORT.rsplit(":", 1)
WINDOW = 4
BASE = "http://" + HOSTPORT
WS = "ws://" + HOSTPORT


def status_kb(field):
    return proc_status_kb(PID, field)


async def stream_all(url, frames):
    """Streams `frames` on a new robot stream with at most WINDOW unanswered
    (a robot's own answers then never fill its queue); the answers, in order."""
    async with websockets.connect(url, max_size=2**22, compression=None) as ws:
        answers, sent = [], 0
        while len(answers) < len(frames):
            while sent < len(frames) and sent - len(answers) < WINDOW:
                await ws.send(json.dumps(frames[sent]))
                sent += 1
            answers.append(json.loads(await asyncio.wait_for(ws.recv(), 60)))
    return answers


session = [json.loads(l) for l in open(f"{DATA}/LH0.frames.jsonl") if l.strip()]
# The session six times, as six robots: ~360 events, ~47 KB, about twice what
# the queue and the two sockets held for the lazy subscriber in measured runs
# (160–200 events, the small events plus a ~10 KB edges_refined); with three
# robots' 182 events they held everything in 2 of 3 runs and the test failed.
ROBOTS = ["r-a", "r-b", "r-c", "r-d", "r-e", "r-f"]
world = json.load(open(f"{DATA}/world.json"))
call(BASE, "POST", "/v1/maps", {"name": "hall", "landmark_classes": world["landmark_classes"],
                                "dynamic_classes": world["dynamic_classes"]}, expect=201)


async def main():
    events = []
    reader_closed = []

    async def read_all():
        async with websockets.connect(f"{WS}/v1/maps/hall/events", max_size=2**22, compression=None) as ev:
            try:
                while True:
                    events.append(json.loads(await ev.recv()))
            except websockets.ConnectionClosed as e:
                reader_closed.append(e.code)

    reader = asyncio.create_task(read_all())

    # The lazy subscriber: a small receive buffer set before connect (so the
    # window it advertises stays small), no pings, and no reading after the
    # upgrade — the server's queue, not the sockets, must absorb what follows.
    sock = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
    sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 4096)
    sock.connect((HOST, int(PORT)))
    lazy = await websockets.connect(f"{WS}/v1/maps/hall/events", sock=sock, max_size=2**22, max_queue=None,
                                    compression=None, ping_interval=None, close_timeout=5)
    lazy.transport.pause_reading()
    await asyncio.sleep(0.3)
    rss_before, hwm_before = status_kb("VmRSS"), status_kb("VmHWM")

    for robot in ROBOTS:
        frames = [dict(f, robot_id=robot) for f in session]
        answers = await stream_all(f"{WS}/v1/maps/hall/stream?robot={robot}", frames)
        if [a.get("seq") for a in answers] != [f["seq"] for f in frames]:
            fail(f"robot {robot}: answers out of order or missing")
        if any("state" not in a or a.get("duplicate") for a in answers):
            fail(f"robot {robot}: every frame must be answered with a state, none duplicate")
    ok(f"{len(ROBOTS)} robots streamed {len(session)} frames each: every answer in order while a subscriber "
       f"did not read")

    await asyncio.sleep(1.0)  # the reader catches up with the last events
    rss_after, hwm_after = status_kb("VmRSS"), status_kb("VmHWM")
    published = [e for e in events if e["type"] != "hello"]
    added = [e for e in published if e["type"] == "node_added"]
    if not added:
        fail("the reading subscriber saw no node_added")
    ok(f"the reading subscriber got {len(published)} events ({len(added)} node_added) "
       f"({sum(len(json.dumps(e)) for e in published)} bytes)")

    # The lazy one reads again: what the server kept for it, then resync, then
    # the close.
    lazy.transport.resume_reading()
    got = []
    code = reason = None
    try:
        while True:
            got.append(json.loads(await asyncio.wait_for(lazy.recv(), 30)))
    except websockets.ConnectionClosed as e:
        code, reason = e.code, e.reason
    except asyncio.TimeoutError:
        fail(f"the lazy subscriber was never closed (got {len(got)} messages, last {got[-1:]})")
    if not got or got[0].get("type") != "hello":
        fail(f"the lazy subscriber's first message is not hello: {got[:1]}")
    if got[-1].get("type") != "resync" or not isinstance(got[-1].get("revision"), int):
        fail(f"the lazy subscriber's last message is not a resync event: {got[-1]}")
    if (code, reason) != (4000, "resync"):
        fail(f"the lazy subscriber was closed with {code} {reason!r}, want 4000 'resync'")
    kept = got[1:-1]
    if kept != published[:len(kept)]:
        fail("the events kept for the lazy subscriber are not the first ones published, in order")
    if len(kept) >= len(published):
        fail(f"the lazy subscriber got all {len(published)} events: its queue never filled")
    if got[-1]["revision"] < (kept[-1]["revision"] if kept else 0):
        fail("the resync revision is before the last event delivered")
    ok(f"the lazy subscriber, reading again: hello, the first {len(kept)} of {len(published)} events in order "
       f"(queue {QUEUE} + socket buffers), then resync at revision {got[-1]['revision']}, then close "
       f"{code} {reason!r}")

    if reader.done():
        fail(f"the reading subscriber was closed: {reader_closed}")
    reader.cancel()
    growth = rss_after - rss_before
    print(f"server VmRSS {rss_before} → {rss_after} kB (growth {growth} kB), "
          f"VmHWM {hwm_before} → {hwm_after} kB")
    if growth > 64 * 1024:
        fail(f"server RSS grew by {growth} kB while a subscriber did not read")
    ok("server memory bounded while a subscriber did not read")

    # A robot that stops reading its answers: tiny receive buffer, transport
    # paused after the upgrade, then frames sent without reading.
    robot = "r-lazy"
    frames = [dict(f, robot_id=robot) for f in session]
    sock = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
    sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 4096)
    sock.connect((HOST, int(PORT)))
    ws = await websockets.connect(f"{WS}/v1/maps/hall/stream?robot={robot}", sock=sock, max_size=2**22,
                                  max_queue=None, compression=None, ping_interval=None, close_timeout=5)
    ws.transport.pause_reading()
    for f in frames:
        await ws.send(json.dumps(f))
    await asyncio.sleep(3.0)  # the server maps and answers what it can
    ws.transport.resume_reading()
    got, code = [], None
    try:
        while True:
            got.append(json.loads(await asyncio.wait_for(ws.recv(), 30)))
    except websockets.ConnectionClosed as e:
        code = e.code
    except asyncio.TimeoutError:
        fail(f"a robot that did not read was never closed ({len(got)} answers)")
    if code != 1008:
        fail(f"a robot that did not read its answers was closed {code}, want 1008 ({len(got)} answers)")
    if len(got) >= len(frames):
        fail(f"all {len(frames)} answers came back: the queue never filled")
    if [a.get("seq") for a in got] != [f["seq"] for f in frames[:len(got)]]:
        fail("the answers before the close are not the first frames' answers, in order")
    again = await stream_all(f"{WS}/v1/maps/hall/stream?robot={robot}", frames)
    if [a.get("seq") for a in again] != [f["seq"] for f in frames]:
        fail("resent frames: answers out of order or missing")
    duplicates = sum(1 for a in again if a.get("duplicate"))
    if duplicates < len(got):
        fail(f"only {duplicates} resent frames were duplicates; {len(got)} had been answered before")
    ok(f"a robot that stopped reading: {len(got)} of {len(frames)} answers in order, then close {code}; "
       f"resent on a new stream, all answered in order, {duplicates} as duplicate (committed before)")


asyncio.run(main())
