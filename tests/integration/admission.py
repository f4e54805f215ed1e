"""Admission by sojourn (--admission-target-ms, api/admission.h) on the real
server: robots flooding a map past the target are refused, before their
frames are parsed or applied, and a trickle is never refused.

With ADMISSION=on the server runs with a target far below any commit time
(every interval with enough commits is "slow"):
- four robots sending frames back to back over HTTP for 2 s: some frames are
  refused 503 with Retry-After and an application/problem+json body that
  says the map is over capacity; others are admitted;
- /metrics counts every refusal (oltsm_map_admission_refused_frames);
- a refused frame changed nothing: every robot's last committed seq is its
  last admitted frame, not a later refused one;
- once the flood stops the refusals decay (the refuse fraction on /metrics
  is 0 again), and a robot sending 10 frames/s
  (far below the n_min commits per interval) is never refused;
- a robot whose token holds 30 frames, streaming while the map refuses for
  capacity, gets exactly 30 frames applied: a capacity refusal is not charged
  to its token;
- over the robot stream (400 frames/s), a frame refused past capacity is answered with a
  slow_down of reason "capacity" (one message per frame).
With ADMISSION=off (--admission-target-ms 0) the same flood is never
refused and nothing is measured. With ADMISSION=default (no flag: on, 0.7 ms)
the delay it compares (its 75th percentile) is on /metrics and a robot at 10 frames/s is never refused.

usage: admission.py HOST:PORT DATASET_DIR on|off|default
"""
import asyncio
import json
import sys
import threading
import time
import urllib.error
import urllib.request

import websockets

HOSTPORT, DATA, ADMISSION = sys.argv[1], sys.argv[2], sys.argv[3]
BASE = "http://" + HOSTPORT
WS = "ws://" + HOSTPORT
FLOOD_S = 2.0
ADMIN = "admission-admin-token"      # admission_test.sh's tokens file
METERED = "admission-metered-token"  # robot "metered": burst 30, practically no refill
METERED_BURST = 30


def fail(msg):
    print("FAIL:", msg)
    sys.exit(1)


def ok(msg):
    print("ok:", msg)


AUTH = {"authorization": "Bearer " + ADMIN}


def request(method, path, body=None):
    req = urllib.request.Request(BASE + path, data=None if body is None else json.dumps(body).encode(),
                                 method=method)
    req.add_header("content-type", "application/json")
    req.add_header("authorization", "Bearer " + ADMIN)
    try:
        with urllib.request.urlopen(req, timeout=30) as r:
            return r.status, dict(r.headers), json.loads(r.read())
    except urllib.error.HTTPError as e:
        return e.code, dict(e.headers), json.loads(e.read())


frames = [json.loads(l) for l in open(f"{DATA}/LH0.frames.jsonl") if l.strip()]
world = json.load(open(f"{DATA}/world.json"))
st, _, _ = request("POST", "/v1/maps", {"name": "hall", "landmark_classes": world["landmark_classes"],
                                        "dynamic_classes": world["dynamic_classes"]})
if st != 201:
    fail(f"create map: {st}")


def frame(robot, boot, seq):
    f = dict(frames[(seq - 1) % len(frames)])
    f["robot_id"], f["boot_id"], f["seq"] = robot, boot, seq
    return f


def gauge(name):
    with urllib.request.urlopen(urllib.request.Request(BASE + "/metrics", headers=AUTH), timeout=30) as r:
        for line in r.read().decode().splitlines():
            if line.startswith(name + '{map="hall"}'):
                return float(line.split()[-1])
    fail(f"/metrics has no {name} for map hall")


def trickle(boot, where):
    """20 frames at 10/s from robot "trickle": every one must be admitted."""
    statuses = []
    for seq in range(1, 21):
        statuses.append(request("POST", "/v1/maps/hall/frames", frame("trickle", boot, seq))[0])
        time.sleep(0.1)
    if any(s != 200 for s in statuses):
        fail(f"{where}: a robot at 10 frames/s must never be refused: {statuses}")


if ADMISSION == "default":
    # On by default: the delay (75th percentile) it compares with its target is on
    # /metrics once frames commit; a robot at 10 frames/s is never refused.
    trickle("t", "default server")
    delay = gauge("oltsm_map_admission_delay_seconds")
    if not 0 < delay < 1:
        fail(f"default server: admission must be on (a delay on /metrics), got {delay}")
    if gauge("oltsm_map_admission_refused_frames") != 0:
        fail("default server: nothing refused at 10 frames/s")
    ok(f"default server: admission on (75th-percentile delay net of the disk {1000 * delay:.2f} ms), "
       "20 frames at 10/s all admitted")
    sys.exit(0)

results = {}  # robot → [(seq, status, headers, body)]


def flood(robot):
    out, seq, end = [], 0, time.monotonic() + FLOOD_S
    while time.monotonic() < end:
        seq += 1
        st, headers, body = request("POST", "/v1/maps/hall/frames", frame(robot, "flood", seq))
        out.append((seq, st, headers, body))
    results[robot] = out


robots = [f"flood-{k}" for k in range(4)]
threads = [threading.Thread(target=flood, args=(r,)) for r in robots]
for t in threads:
    t.start()
for t in threads:
    t.join()
answers = [a for r in robots for a in results[r]]
by_status = {}
for a in answers:
    by_status[a[1]] = by_status.get(a[1], 0) + 1
refused = [a for a in answers if a[1] == 503]
if set(by_status) - {200, 503}:
    fail(f"only 200 and 503 expected: {by_status}")
if ADMISSION == "off":
    if refused:
        fail(f"admission off: the flood must not be refused: {by_status}")
    with urllib.request.urlopen(urllib.request.Request(BASE + "/metrics", headers=AUTH), timeout=30) as r:
        text = r.read().decode()
    if 'oltsm_map_admission_refused_frames{map="hall"} 0' not in text:
        fail("admission off: /metrics must count 0 refusals for map hall")
    if gauge("oltsm_map_admission_delay_seconds") != 0:
        fail("admission off: nothing measured, the delay on /metrics must be 0")
    if gauge("oltsm_map_shedding") != 0 or gauge("oltsm_map_shed_episodes") != 0:
        fail("admission off: nothing refused, so the background work must never have been shed")
    ok(f"admission off: {len(answers)} frames in {FLOOD_S:.0f} s, none refused, nothing shed")
    sys.exit(0)
if not refused or by_status.get(200, 0) == 0:
    fail(f"admission on: want some frames refused and some admitted: {by_status}")
for seq, st, headers, body in refused:
    h = {k.lower(): v for k, v in headers.items()}
    if not h.get("content-type", "").startswith("application/problem+json"):
        fail(f"a refusal is not problem+json: {h}")
    if not h.get("retry-after", "").isdigit() or int(h["retry-after"]) < 1:
        fail(f"a refusal without Retry-After: {h}")
    if body.get("status") != 503 or "over capacity" not in body.get("detail", ""):
        fail(f"a refusal that does not say why: {body}")
ok(f"admission on: {len(answers)} frames in {FLOOD_S:.0f} s, {len(refused)} refused 503 with Retry-After "
   f"and a problem body ({refused[0][3]['detail']!r})")

# /metrics says what admission did: every HTTP refusal is counted.
counted = gauge("oltsm_map_admission_refused_frames")
if counted != len(refused):
    fail(f"oltsm_map_admission_refused_frames {counted}, the flood saw {len(refused)} refusals")
ok(f"/metrics: oltsm_map_admission_refused_frames {counted:.0f}, "
   f"refuse fraction {gauge('oltsm_map_admission_refuse_fraction'):.2f}")

# Refusing past capacity, the map sheds its background work (index rounds and
# loop-closure checks spaced out, --shed-hold-ms after the last refusal).
if gauge("oltsm_map_shedding") != 1 or gauge("oltsm_map_shed_episodes") < 1:
    fail(f"refusing past capacity, the map must shed: oltsm_map_shedding {gauge('oltsm_map_shedding')}, "
         f"oltsm_map_shed_episodes {gauge('oltsm_map_shed_episodes')}")
ok(f"/metrics: shedding 1 after the refusals ({gauge('oltsm_map_shed_episodes'):.0f} episode(s))")

# A refused frame changed nothing: the last committed seq is the last admitted one.
for r in robots:
    admitted = [seq for seq, st, _, _ in results[r] if st == 200]
    st, _, view = request("GET", f"/v1/maps/hall/robots/{r}")
    if st != 200 or view.get("last_committed_seq") != max(admitted):
        fail(f"{r}: last committed seq {view.get('last_committed_seq')} is not its last admitted frame "
             f"{max(admitted)} (last sent {results[r][-1][0]}, {results[r][-1][1]})")
last_refused = sum(1 for r in robots if results[r][-1][1] == 503)
ok(f"every robot's last committed seq is its last admitted frame ({last_refused} robots' last frame was refused)")

# The flood over, refusals decay; a robot at 10 frames/s is never refused.
time.sleep(3.0)
if gauge("oltsm_map_admission_refuse_fraction") != 0.0:
    fail("3 s after the flood the refuse fraction must have decayed to 0")
trickle("t", "after the flood")
ok("after the flood, 20 frames at 10/s: all admitted")


# Over the robot stream: frames sent at 400/s, each answered once;
# refusals past capacity are slow_downs of reason "capacity" (a 503 of the
# writer's queue rule is a problem with the frame's seq).
async def metered(start):
    """A robot whose token holds 30 frames (and refills ~never) streams 100
    frames at 100/s while the map refuses a share for capacity. A frame refused
    for capacity must not be charged to the token: exactly 30 are applied, and
    the rest are slowed down for capacity or, once those 30 are spent, for rate."""
    await start.wait()
    async with websockets.connect(f"{WS}/v1/maps/hall/stream?robot=metered&slow_down=immediate",
                                  extra_headers={"authorization": "Bearer " + METERED}, max_size=2**22) as ws:
        for seq in range(1, 101):
            await ws.send(json.dumps(frame("metered", "m", seq)))
            await asyncio.sleep(0.01)
        return [json.loads(await asyncio.wait_for(ws.recv(), 60)) for _ in range(100)]


async def stream():
    sent = 1000  # at about 400/s, for 2.5 s: intervals enough to start refusing
    start_metered = asyncio.Event()
    metered_task = asyncio.create_task(metered(start_metered))
    async with websockets.connect(f"{WS}/v1/maps/hall/stream?robot=streamer&slow_down=immediate",
                                  extra_headers=AUTH, max_size=2**22) as ws:
        async def send():
            for seq in range(1, sent + 1):
                await ws.send(json.dumps(frame("streamer", "s", seq)))
                if seq == 400:
                    start_metered.set()  # refusing by now (1 s at 400/s)
                await asyncio.sleep(0.0025)
        sender = asyncio.create_task(send())
        got = [json.loads(await asyncio.wait_for(ws.recv(), 60)) for _ in range(sent)]
        await sender
    seqs = sorted(m.get("seq", -1) for m in got)
    if seqs != list(range(1, sent + 1)):
        fail(f"stream: want one message per frame, got {len(got)} ({seqs[:5]}...)")
    slow = [m for m in got if m.get("type") == "slow_down"]
    if not slow or any(m.get("reason") != "capacity" or m.get("retry_after_ms", 0) <= 0 for m in slow):
        fail(f"stream: want slow_downs of reason capacity with retry_after_ms: {slow[:3]}")
    applied = [m for m in got if m.get("type") != "slow_down" and "state" in m]
    if not applied:
        fail("stream: no frame admitted")
    ok(f"stream: {sent} frames at 400/s, {len(slow)} slow_down (reason capacity), {len(applied)} applied")

    mgot = await metered_task
    if sorted(m.get("seq", -1) for m in mgot) != list(range(1, 101)):
        fail("metered stream: want one message per frame")
    mapplied = [m for m in mgot if m.get("type") != "slow_down" and "state" in m]
    by_reason = {}
    for m in mgot:
        if m.get("type") == "slow_down":
            by_reason[m.get("reason")] = by_reason.get(m.get("reason"), 0) + 1
    if not by_reason.get("capacity"):
        fail(f"metered stream: no frame refused for capacity (the map was not refusing): {by_reason}")
    if len(mapplied) != METERED_BURST:
        fail(f"metered stream: a token of {METERED_BURST} frames must apply exactly {METERED_BURST} "
             f"however many are refused for capacity: {len(mapplied)} applied, slow_downs {by_reason}")
    ok(f"metered robot (token of {METERED_BURST} frames): {len(mapplied)} applied, slow_downs {by_reason} — "
       "capacity refusals are not charged to the token")


time.sleep(3.0)
asyncio.run(stream())

# The hold over (admission_test.sh starts this server with --shed-hold-ms
# 2000), a frame finds the map no longer shedding.
time.sleep(2.5)
status, _, _ = request("POST", "/v1/maps/hall/frames", frame("trickle", "after-hold", 1))
if status != 200 or gauge("oltsm_map_shedding") != 0:
    fail(f"2.5 s after the last refusal (hold 2 s) the map must have stopped shedding: frame {status}, "
         f"oltsm_map_shedding {gauge('oltsm_map_shedding')}")
ok("2.5 s after the last refusal: no longer shedding")
