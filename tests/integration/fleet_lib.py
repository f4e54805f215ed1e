"""Shared by the fleet and shutdown tests (issue 8): a small HTTP client, the
robot stream over WebSocket (python3-websockets 10, asyncio), dataset loading.
Debian's /usr/bin/python3 only."""
import asyncio
import json
import subprocess
import sys
import time
import urllib.error
import urllib.request

import websockets


def fail(msg):
    print("FAIL:", msg, flush=True)
    sys.exit(1)


def ok(msg):
    print("ok:", msg, flush=True)


def call(base, method, path, body=None, expect=None, timeout=30):
    """Returns (status, parsed JSON or None)."""
    data = None if body is None else json.dumps(body).encode()
    req = urllib.request.Request(base + path, data=data, method=method)
    if data is not None:
        req.add_header("content-type", "application/json")
    try:
        with urllib.request.urlopen(req, timeout=timeout) as r:
            status, text = r.status, r.read().decode()
    except urllib.error.HTTPError as e:
        status, text = e.code, e.read().decode()
    if expect is not None and status != expect:
        fail(f"{method} {path}: want {expect}, got {status}: {text[:400]}")
    try:
        return status, (json.loads(text) if text else None)
    except ValueError:
        return status, None


def proc_status_kb(pid, field):
    """A field of /proc/PID/status in kB (VmRSS, VmHWM), 0 if absent."""
    with open(f"/proc/{pid}/status") as f:
        for line in f:
            if line.startswith(field + ":"):
                return int(line.split()[1])
    return 0


def load_jsonl(path):
    with open(path) as f:
        return [json.loads(line) for line in f if line.strip()]


def ws_url(base, path):
    return "ws://" + base[len("http://"):] + path


def stamp_s(frame):
    return frame["stamp"]["sec"] + frame["stamp"]["nanosec"] * 1e-9


class StreamRobot:
    """One robot on the WebSocket robot stream: sends its frames with up to
    `window` unanswered, matches answers in order. `answered` holds every
    answer (frame seq → answer) that came back; the connection may die at
    any time (the server is killed), which ends the run quietly."""

    def __init__(self, base, map_name, robot_id, frames, window=8, speed=None):
        self.base, self.map, self.robot_id = base, map_name, robot_id
        self.frames = frames
        self.window = window
        # None: as fast as the window allows; else each frame leaves at its
        # stamp's offset from the first frame divided by `speed` (1 = the
        # robot's own rate, as a robot sends).
        self.speed = speed
        self.answers = []  # (frame, answer) in order
        self.closed_code = None

    async def run(self, stop_after=None):
        url = ws_url(self.base, f"/v1/maps/{self.map}/stream?robot={self.robot_id}")
        try:
            async with websockets.connect(url, max_size=1 << 22, open_timeout=10) as ws:
                pending = asyncio.Queue()
                sem = asyncio.Semaphore(self.window)

                async def reader():
                    while True:
                        text = await ws.recv()
                        frame = await pending.get()
                        self.answers.append((frame, json.loads(text)))
                        sem.release()

                rtask = asyncio.ensure_future(reader())
                start = time.monotonic()
                try:
                    for frame in self.frames:
                        if stop_after is not None and time.monotonic() - start > stop_after:
                            break
                        acq = asyncio.ensure_future(sem.acquire())
                        done, _ = await asyncio.wait({acq, rtask}, return_when=asyncio.FIRST_COMPLETED)
                        if acq not in done:  # the reader ended: the connection is gone
                            acq.cancel()
                            break
                        if self.speed:
                            due = start + (stamp_s(frame) - stamp_s(self.frames[0])) / self.speed
                            if due > time.monotonic():
                                await asyncio.sleep(due - time.monotonic())
                        await pending.put(frame)
                        await ws.send(json.dumps(frame))
                    # Wait for the last answers.
                    while not pending.empty() and not rtask.done():
                        await asyncio.sleep(0.01)
                    while len(self.answers) < self.sent_count(pending) and not rtask.done():
                        await asyncio.sleep(0.01)
                finally:
                    rtask.cancel()
                    try:
                        await rtask
                    except BaseException:
                        pass
                self.closed_code = ws.close_code
        except (websockets.exceptions.ConnectionClosed, OSError, asyncio.TimeoutError,
                websockets.exceptions.InvalidStatusCode, websockets.exceptions.InvalidMessage) as e:
            self.closed_code = getattr(e, "code", None)

    def sent_count(self, pending):
        return len(self.answers) + pending.qsize()

    def last_answered_seq(self):
        """The highest seq answered as a frame (not a problem)."""
        seqs = [a["seq"] for _, a in self.answers if "duplicate" in a]
        return max(seqs) if seqs else None


def start_server(binary, data_dir, log_path, extra=()):
    """Starts the server on a free port; returns (process, base URL)."""
    log = open(log_path, "ab")
    proc = subprocess.Popen([binary, "--data-dir", data_dir, "--listen", "127.0.0.1:0", *extra],
                            stdout=subprocess.PIPE, stderr=log)
    deadline = time.monotonic() + 20
    address, ready = None, False  # the "listening" line's address; "ready": every map open
    while time.monotonic() < deadline:
        line = proc.stdout.readline()
        if not line:
            fail(f"server exited at start (see {log_path})")
        log.write(line)
        log.flush()
        if b'"msg":"listening"' in line:
            address = json.loads(line)["address"]
        ready = ready or b'"msg":"ready"' in line
        if ready and address:
            # Keep draining stdout so the server never blocks on a full pipe.
            import threading

            def drain():
                for rest in proc.stdout:
                    log.write(rest)
                log.flush()

            threading.Thread(target=drain, daemon=True).start()
            return proc, "http://" + address
    fail("no listening and ready lines within 20 s")
