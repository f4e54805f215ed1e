"""The robot stream's slow_down (a frame over its token's rate) in both modes,
against the real server with a tokens file and a real WebSocket client:

- slow_down=in_order (the default): every frame gets exactly one message and
  the messages follow the frames' order, slow_downs included;
- slow_down=immediate: every frame still gets exactly one message and the
  frame answers keep their order, but a slow_down leaves as soon as its frame
  is refused — ahead of earlier frames' answers, which wait for their durable
  commit (over five bursts at least one slow_down must overtake an answer; in
  order, none may);
- a slow_down names its frame's seq, a retry_after_ms and reason "rate"; the refused frames
  were not applied (re-sent later they are new, not duplicates);
- an unknown slow_down value refuses the upgrade with a 400 problem.

usage: stream_slow_down.py HOST:PORT DATASET_DIR
"""
import asyncio
import json
import sys
import time
import urllib.error
import urllib.request

import websockets

HOSTPORT, DATA = sys.argv[1], sys.argv[2]
BASE = "http://" + HOSTPORT
WS = "ws://" + HOSTPORT
ADMIN = "stream-slow-down-admin-token"
ROBOT_TOKEN = "stream-slow-down-robot-token"  # 5 frames/s, burst 3 (stream_slow_down_test tokens)
BURST = 3
SENT = 12
ROUNDS = 5


def fail(msg):
    print("FAIL:", msg)
    sys.exit(1)


def ok(msg):
    print("ok:", msg)


def post(path, body, token=ADMIN):
    req = urllib.request.Request(BASE + path, data=json.dumps(body).encode(), method="POST")
    req.add_header("content-type", "application/json")
    req.add_header("authorization", "Bearer " + token)
    with urllib.request.urlopen(req, timeout=30) as r:
        return json.loads(r.read())


frames = [json.loads(l) for l in open(f"{DATA}/LH0.frames.jsonl") if l.strip()]
world = json.load(open(f"{DATA}/world.json"))
post("/v1/maps", {"name": "hall", "landmark_classes": world["landmark_classes"],
                  "dynamic_classes": world["dynamic_classes"]})
ROBOT = "slow-robot"
HEADERS = {"authorization": "Bearer " + ROBOT_TOKEN}


def robot_frame(i, boot):
    f = dict(frames[i % len(frames)])
    f["robot_id"], f["boot_id"], f["seq"] = ROBOT, boot, i + 1
    return f


async def burst(mode, boot, first):
    """Sends SENT frames back to back on a new stream; returns the messages
    received, in arrival order (one per frame is required)."""
    url = f"{WS}/v1/maps/hall/stream?robot={ROBOT}" + (f"&slow_down={mode}" if mode else "")
    async with websockets.connect(url, extra_headers=HEADERS, max_size=2**22) as ws:
        for i in range(first, first + SENT):
            await ws.send(json.dumps(robot_frame(i, boot)))
        got = [json.loads(await asyncio.wait_for(ws.recv(), 30)) for _ in range(SENT)]
        try:
            extra = await asyncio.wait_for(ws.recv(), 0.5)
            fail(f"{mode}: a message more than one per frame: {extra}")
        except asyncio.TimeoutError:
            pass
    return got


def check(mode, got, first):
    seqs = [m.get("seq") for m in got]
    want = list(range(first + 1, first + SENT + 1))
    if sorted(seqs) != want:
        fail(f"{mode}: want one message per frame {want}, got seqs {seqs}")
    slow = [m for m in got if m.get("type") == "slow_down"]
    answers = [m for m in got if m.get("type") != "slow_down"]
    if not slow or len(answers) < BURST:
        fail(f"{mode}: want the burst answered and the rest slowed down: {len(answers)} answers, {len(slow)} slow_down")
    if any(not isinstance(m.get("retry_after_ms"), int) or m["retry_after_ms"] <= 0 for m in slow):
        fail(f"{mode}: a slow_down without a positive retry_after_ms: {slow}")
    if any(m.get("reason") != "rate" for m in slow):
        fail(f"{mode}: a token's slow_down must give reason \"rate\": {slow}")
    if any("state" not in m or m.get("duplicate") for m in answers):
        fail(f"{mode}: a frame answer that is not a fresh application: {answers}")
    answer_seqs = [m["seq"] for m in answers]
    if answer_seqs != sorted(answer_seqs):
        fail(f"{mode}: frame answers out of order: {answer_seqs}")
    # A slow_down overtakes when it arrives before the answer of an earlier frame.
    overtakes = sum(1 for k, m in enumerate(got) if m.get("type") == "slow_down"
                    and any(a["seq"] < m["seq"] for a in got[k + 1:] if a.get("type") != "slow_down"))
    return len(answers), len(slow), overtakes, [m["seq"] for m in slow]


async def main():
    first = 0
    totals = {}
    for mode in (None, "in_order", "immediate"):
        overtook = 0
        for r in range(ROUNDS):
            time.sleep(1.0)  # the bucket refills to its burst
            got = await burst(mode, f"boot-{mode}-{r}", first)
            answered, slowed, overtakes, slow_seqs = check(mode or "default", got, first)
            if mode != "immediate" and [m.get("seq") for m in got] != list(range(first + 1, first + SENT + 1)):
                fail(f"{mode or 'default'}: messages out of frame order: {[m.get('seq') for m in got]}")
            overtook += overtakes
            first += SENT
        totals[mode or "default"] = overtook
    if totals["default"] or totals["in_order"]:
        fail(f"in order, no slow_down may overtake an answer: {totals}")
    if totals["immediate"] < 1:
        fail(f"slow_down=immediate: no slow_down overtook an earlier frame's answer in {ROUNDS} bursts")
    ok(f"{ROUNDS} bursts of {SENT} frames per mode: one message per frame, answers in order; slow_downs "
       f"overtaking earlier answers: default {totals['default']}, in_order {totals['in_order']}, "
       f"immediate {totals['immediate']}")

    # A slowed-down frame was not applied: re-sent (same boot, same seq) it is new.
    time.sleep(1.0)
    boot = "boot-resend"
    got = await burst("immediate", boot, first)
    slowed = sorted(m["seq"] for m in got if m.get("type") == "slow_down")
    time.sleep(1.0)
    async with websockets.connect(f"{WS}/v1/maps/hall/stream?robot={ROBOT}", extra_headers=HEADERS,
                                  max_size=2**22) as ws:
        await ws.send(json.dumps(robot_frame(slowed[0] - 1, boot)))
        again = json.loads(await asyncio.wait_for(ws.recv(), 30))
    if again.get("seq") != slowed[0] or again.get("duplicate") is not False or "state" not in again:
        fail(f"a slowed-down frame re-sent must be applied as new: {again}")
    ok(f"a slowed-down frame (seq {slowed[0]}) re-sent later is applied, duplicate: false")

    # An unknown mode: the upgrade is refused with a problem.
    try:
        async with websockets.connect(f"{WS}/v1/maps/hall/stream?robot={ROBOT}&slow_down=later",
                                      extra_headers=HEADERS):
            fail("slow_down=later must refuse the upgrade")
    except websockets.InvalidStatusCode as e:
        if e.status_code != 400:
            fail(f"slow_down=later: want 400, got {e.status_code}")
    ok("slow_down=later → 400")


asyncio.run(main())
