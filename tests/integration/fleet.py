"""The fleet on one map (issue 8), against the real server binary.

  fleet.py two-robots BASE DATASET_DIR
      Two robots map the two halves of a generated hallway at the same time,
      overlapping by 10 m: robot A drives LH0 from x = 1 to 40 m, robot B
      drives LH2 from x = 30 to 69 m, both on WebSocket streams at once; an
      operator listens on the event stream. Afterwards: one component, node
      count within 10 % of the objects seen >= m times in either session,
      duplicates <= 3 %, a node_merged event on the stream.

  fleet.py kill-loop SERVER DATA_DIR DATASET_DIR ITERATIONS LOG
      Several robots stream; the server is killed with SIGKILL at a random
      moment and restarted, ITERATIONS times. After each restart: every
      robot's last committed seq >= the last one answered, answered frames
      re-sent are duplicate: true, the sessions come back lost (or new), and
      robots relocalize (tracking again) as they go on.
"""
import asyncio
import json
import os
import random
import signal
import sys
import time

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from fleet_lib import StreamRobot, call, fail, load_jsonl, ok, start_server, ws_url  # noqa: E402

import websockets  # noqa: E402

M = 3  # MappingThresholds.promote_frames: frames a tentative needs (core/map_settings.h)
# The two robots send at SPEED times their own 10 Hz (FLEET_SPEED; 0 = as
# fast as the stream window allows). Loop closure matches against the walk
# index the maintainer publishes, which trails the graph by up to a refresh
# interval (0.5 s): a robot's frames reach the map at its sensor's rate, and
# a replay much faster than that sees the other robot's newest nodes late.
SPEED = float(os.environ.get("FLEET_SPEED", "4")) or None


def half(frames, truth, lo, hi):
    keep = [k for k, t in enumerate(truth) if lo <= t["pose"]["x"] <= hi]
    return [frames[k] for k in keep], [truth[k] for k in keep]


async def listen_events(base, map_name, events, stop):
    async with websockets.connect(ws_url(base, f"/v1/maps/{map_name}/events"), max_size=1 << 24) as ws:
        while not stop.is_set():
            try:
                text = await asyncio.wait_for(ws.recv(), 0.2)
            except asyncio.TimeoutError:
                continue
            events.append(json.loads(text))


def components(base, map_name):
    """Connected components of the committed graph (all nodes, all edges)."""
    nodes, token = [], None
    while True:
        q = f"/v1/maps/{map_name}/nodes?limit=1000" + (f"&page_token={token}" if token else "")
        _, page = call(base, "GET", q, expect=200)
        nodes += [n["id"] for n in page["nodes"]]
        token = page.get("next_page_token")
        if not token:
            break
    edges, token = [], None
    while True:
        q = f"/v1/maps/{map_name}/edges?limit=5000" + (f"&page_token={token}" if token else "")
        _, page = call(base, "GET", q, expect=200)
        edges += [(e["i"], e["j"]) for e in page["edges"]]
        token = page.get("next_page_token")
        if not token:
            break
    parent = {n: n for n in nodes}

    def find(x):
        while parent[x] != x:
            parent[x] = parent[parent[x]]
            x = parent[x]
        return x

    for i, j in edges:
        if i in parent and j in parent:
            parent[find(i)] = find(j)
    sizes = {}
    for n in nodes:
        r = find(n)
        sizes[r] = sizes.get(r, 0) + 1
    return len(nodes), sorted(sizes.values(), reverse=True)


def two_robots(base, data):
    world = json.load(open(f"{data}/world.json"))
    objects = {o["id"]: o for o in world["objects"]}
    fa, ta = half(load_jsonl(f"{data}/LH0.frames.jsonl"), load_jsonl(f"{data}/LH0.truth.jsonl"), 0, 40)
    fb, tb = half(load_jsonl(f"{data}/LH2.frames.jsonl"), load_jsonl(f"{data}/LH2.truth.jsonl"), 30, 70)
    for f in fa:
        f["robot_id"] = "robot-a"
    # "At the same time": one clock for the fleet, so B's stamps start with A's
    # (LH2 was recorded on another day and hour).
    shift = (fa[0]["stamp"]["sec"] - fb[0]["stamp"]["sec"], fa[0]["stamp"]["nanosec"] - fb[0]["stamp"]["nanosec"])
    for f in fb:
        f["robot_id"] = "robot-b"
        for stamp in (f["stamp"], f["detections"]["header"]["stamp"]):
            ns = stamp["sec"] * 10**9 + stamp["nanosec"] + shift[0] * 10**9 + shift[1]
            stamp["sec"], stamp["nanosec"] = ns // 10**9, ns % 10**9

    def seen(truth):
        c = {}
        for t in truth:
            for d in t["detections"]:
                o = d["object_id"]
                if o is not None and not objects[o].get("dynamic", False):
                    c[o] = c.get(o, 0) + 1
        return c

    ca, cb = seen(ta), seen(tb)
    both = {o for o in ca if o in cb}
    expected = {o for o, n in ca.items() if n >= M} | {o for o, n in cb.items() if n >= M}
    ok(f"robot A {len(fa)} frames (x 0-40 m), robot B {len(fb)} frames (x 30-70 m); "
       f"{len(both)} landmarks seen by both; {len(expected)} objects seen >= {M} times in either session")
    if len(both) < 6:
        fail("the overlap holds fewer than 6 landmarks seen by both")

    call(base, "POST", "/v1/maps", {"name": "fleet", "landmark_classes": world["landmark_classes"],
                                    "dynamic_classes": world["dynamic_classes"]}, expect=201)

    async def main():
        events, stop = [], asyncio.Event()
        listener = asyncio.ensure_future(listen_events(base, "fleet", events, stop))
        await asyncio.sleep(0.3)
        a = StreamRobot(base, "fleet", "robot-a", fa, speed=SPEED)
        b = StreamRobot(base, "fleet", "robot-b", fb, speed=SPEED)
        t0 = time.monotonic()

        async def later(robot, lag_s):  # FLEET_LAG_A / FLEET_LAG_B: start one robot later (diagnostics)
            await asyncio.sleep(lag_s)
            await robot.run()
        await asyncio.gather(later(a, float(os.environ.get("FLEET_LAG_A", "0"))),
                             later(b, float(os.environ.get("FLEET_LAG_B", "0"))))
        took = time.monotonic() - t0
        await asyncio.sleep(1.5)  # the last events (edge batches flush within 1 s)
        stop.set()
        await listener
        return a, b, events, took

    a, b, events, took = asyncio.run(main())
    for r, frames in ((a, fa), (b, fb)):
        if len(r.answers) != len(frames):
            fail(f"{r.robot_id}: {len(r.answers)} answers for {len(frames)} frames")
        bad = [ans for _, ans in r.answers if "duplicate" not in ans]
        if bad:
            fail(f"{r.robot_id}: {len(bad)} frames not accepted, first: {bad[0]}")
    ok(f"both robots streamed at once: {len(fa) + len(fb)} frames answered in {took:.1f} s")
    # Each robot's session states over its frames, and the nodes it added in
    # each run of a state: where new nodes come from.
    for r in (a, b):
        runs = []
        for k, (_, ans) in enumerate(r.answers):
            st = ans.get("state", "?")
            added = len(ans.get("new_nodes", []))
            merged = len(ans.get("merged", []))
            if runs and runs[-1][0] == st:
                runs[-1][2] = k
                runs[-1][3] += added
                runs[-1][4] += merged
            else:
                runs.append([st, k, k, added, merged])
        print(f"{r.robot_id} states: " + ", ".join(f"{st} {k0}-{k1} (+{n} nodes, {m} merged)"
                                                   for st, k0, k1, n, m in runs))
        if os.environ.get("FLEET_TRACE"):
            print(f"{r.robot_id} frames adding nodes: " + " ".join(
                f"{k}:+{len(ans.get('new_nodes', []))}" for k, (_, ans) in enumerate(r.answers) if ans.get("new_nodes")))
            print(f"{r.robot_id} frames merging: " + " ".join(
                f"{k}:{len(ans.get('merged', []))}" for k, (_, ans) in enumerate(r.answers) if ans.get("merged")))

    # Node -> true object, from the answers' associations (scoring only), following merges.
    into = {}
    for r, truth in ((a, ta), (b, tb)):
        for (frame, ans), t in zip(r.answers, truth):
            for m in ans.get("merged", []):
                into[m["from"]] = m["into"]

    def resolve(n):
        while n in into:
            n = into[n]
        return n

    def majority_object(key):
        """Node (as `key` names it) -> the true object most of its associations saw."""
        votes = {}
        for r, truth in ((a, ta), (b, tb)):
            for (frame, ans), t in zip(r.answers, truth):
                for assoc in ans.get("associations", []):
                    obj = t["detections"][assoc["detection"]]["object_id"]
                    if obj is not None:
                        v = votes.setdefault(key(assoc["node"]), {})
                        v[obj] = v.get(obj, 0) + 1
        return {n: max(v, key=v.get) for n, v in votes.items()}

    _, info = call(base, "GET", "/v1/maps/fleet", expect=200)
    n_nodes, sizes = components(base, "fleet")
    majority = majority_object(resolve)
    live = [n for n in majority]
    per_object = {}
    for n in live:
        per_object.setdefault(majority[n], []).append(n)
    duplicates = sum(len(ns) - 1 for ns in per_object.values())
    if os.environ.get("FLEET_TRACE"):
        added_by = {}
        for r in (a, b):
            for k, (_, ans) in enumerate(r.answers):
                for n in ans.get("new_nodes", []):
                    added_by[n] = f"{r.robot_id}@{k}"
        obj_of = majority_object(lambda n: n)  # before merges: what each id was when added
        for r in (a, b):
            for k, (_, ans) in enumerate(r.answers):
                for m in ans.get("merged", []):
                    print(f"{r.robot_id}@{k} merged node {m['from']} (object {obj_of.get(m['from'])}) "
                          f"into {m['into']} (object {obj_of.get(m['into'])})")
        _, page = call(base, "GET", "/v1/maps/fleet/export", expect=200)
        for n in sorted(page["nodes"], key=lambda n: n["id"]):
            o = objects.get(majority.get(n["id"]))
            p = n.get("position") or {}
            if o and p:
                print(f"node {n['id']} object {o['id']} added {added_by.get(n['id'], '?')}: layout - truth = "
                      f"({p['x'] - o['position']['x']:+.1f}, {p['y'] - o['position']['y']:+.1f})")
        for e in page["edges"]:
            oi, oj = objects.get(majority.get(e["i"])), objects.get(majority.get(e["j"]))
            if oi and oj:
                tx = oj["position"]["x"] - oi["position"]["x"]
                ty = oj["position"]["y"] - oi["position"]["y"]
                err = ((e["d"]["x"] - tx) ** 2 + (e["d"]["y"] - ty) ** 2) ** 0.5
                if err > 3.0:
                    print(f"edge {e['i']}-{e['j']} (objects {oi['id']}-{oj['id']}, n_obs {e['n_obs']}): "
                          f"d ({e['d']['x']:+.1f}, {e['d']['y']:+.1f}) truth ({tx:+.1f}, {ty:+.1f}), off {err:.1f} m")
        for obj, ns in sorted(per_object.items(), key=lambda kv: str(kv[0])):
            if len(ns) > 1:
                print(f"duplicate object {obj}: nodes " + ", ".join(f"{n} (added {added_by.get(n, '?')})" for n in ns))
    dup_frac = duplicates / max(info["nodes"], 1)
    merged_events = [e for e in events if e.get("type") == "node_merged"]
    added_events = [e for e in events if e.get("type") == "node_added"]
    frame_ids = {r.robot_id: (r.answers[-1][1].get("pose") or {}).get("header", {}).get("frame_id") for r in (a, b)}
    ok(f"map: {info['nodes']} nodes ({n_nodes} listed), {info['edges']} edges, revision {info['revision']}; "
       f"components by size {sizes[:5]}; expected objects {len(expected)} "
       f"(node count off by {100.0 * (info['nodes'] - len(expected)) / len(expected):+.1f} %); "
       f"duplicates {duplicates} ({100.0 * dup_frac:.1f} %); events: {len(added_events)} node_added, "
       f"{len(merged_events)} node_merged, {len(events)} in all; final pose frames {frame_ids}")
    if len(sizes) != 1:
        fail(f"{len(sizes)} components after both robots, want 1")
    if abs(info["nodes"] - len(expected)) > 0.10 * len(expected):
        fail(f"node count {info['nodes']} not within 10 % of {len(expected)}")
    if dup_frac > 0.03:
        fail(f"duplicates {100.0 * dup_frac:.1f} % > 3 %")
    if not merged_events:
        fail("no node_merged event on the operator stream")
    if any("revision" not in e for e in events):
        fail("an event without a revision")
    ok("one component, node count within 10 %, duplicates <= 3 %, the merge seen on the event stream")


def kill_loop(server, data_dir, data, iterations, log_path):
    world = json.load(open(f"{data}/world.json"))
    sessions = ["LH0", "LH2", "LH4", "LH1"]
    streams = {s: load_jsonl(f"{data}/{s}.frames.jsonl") for s in sessions}
    robots = {f"k-{s.lower()}": s for s in sessions}
    cursor = {r: 0 for r in robots}             # next frame index to send
    boot = {r: 0 for r in robots}               # wraps get a new boot id
    last_answered = {}                          # robot -> (boot_id, seq, frame)
    rng = random.Random(int(os.environ.get("OLTSM_FLEET_SEED", "8")))
    relocalized = {r: 0 for r in robots}
    checked = resent = 0
    proc, base = start_server(server, data_dir, log_path)
    call(base, "POST", "/v1/maps", {"name": "crash", "landmark_classes": world["landmark_classes"],
                                    "dynamic_classes": world["dynamic_classes"]}, expect=201)

    def frames_for(r, n):
        out = []
        src = streams[robots[r]]
        for _ in range(n):
            if cursor[r] >= len(src):
                cursor[r] = 0
                boot[r] += 1
            f = dict(src[cursor[r]])
            f["robot_id"] = r
            f["boot_id"] = f"{r}-boot{boot[r]}"
            f["seq"] = cursor[r] + 1
            cursor[r] += 1
            out.append(f)
        return out

    t_start = time.monotonic()
    for it in range(iterations + 1):
        final = it == iterations
        if it > 0:
            proc, base = start_server(server, data_dir, log_path)
            # Every robot: committed >= answered; sessions back lost (or new); re-sent frames duplicate.
            for r, (boot_id, seq, frame) in last_answered.items():
                status, view = call(base, "GET", f"/v1/maps/crash/robots/{r}")
                if status != 200:
                    fail(f"iteration {it}: GET /robots/{r} answered {status} after the restart")
                if view["boot_id"] == boot_id and view["last_committed_seq"] < seq:
                    fail(f"iteration {it}: {r} last committed seq {view['last_committed_seq']} < last answered {seq}")
                if view["boot_id"] != boot_id:
                    fail(f"iteration {it}: {r} boot {view['boot_id']}, last answered in boot {boot_id}")
                if view["state"] not in ("lost", "new"):
                    fail(f"iteration {it}: {r} session came back {view['state']}, want lost or new")
                checked += 1
                _, again = call(base, "POST", "/v1/maps/crash/frames", frame, expect=200)
                if not again.get("duplicate"):
                    fail(f"iteration {it}: re-sent answered frame {r} seq {seq} not duplicate: {again}")
                resent += 1
        # Stream for a random while (the last round long enough to relocalize), then kill -9.
        budget = 4.0 if final else rng.uniform(0.4, 1.4)
        batch = {r: frames_for(r, 300 if final else 120) for r in robots}

        async def go():
            rs = [StreamRobot(base, "crash", r, batch[r], window=4) for r in robots]
            tasks = [asyncio.ensure_future(x.run(stop_after=budget)) for x in rs]
            if not final:
                await asyncio.sleep(rng.uniform(0.2, budget))
                os.kill(proc.pid, signal.SIGKILL)
            await asyncio.gather(*tasks)
            return rs

        rs = asyncio.run(go())
        if not final:
            proc.wait()
        for x in rs:
            got = [(f, a) for f, a in x.answers if "duplicate" in a]
            if got:
                f, a = got[-1]
                last_answered[x.robot_id] = (a["boot_id"], a["seq"], f)
            states = [a["state"] for _, a in got]
            if it > 0 and "tracking" in states:
                relocalized[x.robot_id] += 1
            # Frames not answered were never acknowledged: resend them next round.
            if x.answers and len(x.answers) < len(batch[x.robot_id]):
                pass
            sent_up_to = (x.answers[-1][0]["seq"] if x.answers else batch[x.robot_id][0]["seq"] - 1)
            first = batch[x.robot_id][0]
            if first["boot_id"] == f"{x.robot_id}-boot{boot[x.robot_id]}":
                cursor[x.robot_id] = sent_up_to
        print(f"  iteration {it}: answered " +
              ", ".join(f"{r}={last_answered.get(r, ('', 0))[1]}" for r in robots), flush=True)
    took = time.monotonic() - t_start
    ok(f"{iterations} kill -9 + restart rounds in {took:.0f} s: {checked} committed-seq checks, "
       f"{resent} re-sent frames answered duplicate; rounds in which each robot was tracking again: "
       f"{relocalized}")
    # The final round ran 4 s without a kill: each robot must have relocalized in it or before.
    if any(v == 0 for v in relocalized.values()):
        fail(f"a robot never relocalized after a restart: {relocalized}")
    proc.send_signal(signal.SIGTERM)
    rc = proc.wait(timeout=10)
    if rc != 0:
        fail(f"server exited {rc} after SIGTERM")


if __name__ == "__main__":
    if sys.argv[1] == "two-robots":
        two_robots(sys.argv[2], sys.argv[3])
    elif sys.argv[1] == "kill-loop":
        kill_loop(sys.argv[2], sys.argv[3], sys.argv[4], int(sys.argv[5]), sys.argv[6])
    else:
        fail("usage: fleet.py two-robots BASE DATA | kill-loop SERVER DATA_DIR DATASET ITER LOG")
