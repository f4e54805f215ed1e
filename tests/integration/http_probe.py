#!/usr/bin/python3
"""Raw-socket probes for the integration scripts: what curl cannot send
(bad framing, trickled headers, pipelining, idle connections, connection
floods, hand-made WebSocket frames). Prints what it saw, one fact a line;
the calling script asserts. Run with Debian's /usr/bin/python3.

usage: http_probe.py PORT COMMAND [ARGS]
  send REQUEST           REQUEST with \\r\\n escapes; prints the status line,
                         the headers and body, and CLOSED if the server closed.
  slow INTERVAL          trickles a header a byte per INTERVAL s; prints the
                         seconds until the server cut it, and what it sent.
  pipeline               two requests in one write; prints both status lines.
  sequential             request, answer, request on the same socket.
  idle                   one request, then waits; prints seconds to close.
  cap N                  holds N idle connections, opens one more: prints its
                         status line, Retry-After and ms to the answer.
  ws PATH CASE           WebSocket on PATH; CASE: text, oversize, badutf8,
                         binary, ping, hold (waits for the server's close).
"""
import base64
import os
import socket
import struct
import sys
import time

HOST = "127.0.0.1"


def connect(port, timeout=10.0):
    s = socket.create_connection((HOST, port), timeout=timeout)
    s.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
    return s


_pending = {}  # socket → bytes read past the last response (pipelining)


def read_response(s):
    """Reads one HTTP response (Content-Length framed). Returns (head, body)
    or (None, b"") if the connection closed first. Bytes past the response
    are kept for the next call on the same socket."""
    data = _pending.pop(s, b"")
    while b"\r\n\r\n" not in data:
        chunk = s.recv(65536)
        if not chunk:
            return None, data
        data += chunk
    head, rest = data.split(b"\r\n\r\n", 1)
    length = 0
    for line in head.split(b"\r\n")[1:]:
        name, _, value = line.partition(b":")
        if name.strip().lower() == b"content-length":
            length = int(value.strip())
    while len(rest) < length:
        chunk = s.recv(65536)
        if not chunk:
            break
        rest += chunk
    if len(rest) > length:
        _pending[s] = rest[length:]
    return head.decode("latin-1"), rest[:length]


def closed_within(s, seconds):
    s.settimeout(seconds)
    try:
        while True:
            chunk = s.recv(65536)
            if not chunk:
                return True
    except (socket.timeout, TimeoutError):
        return False
    except ConnectionResetError:
        return True


def cmd_send(port, request):
    s = connect(port)
    s.sendall(request.encode("latin-1").decode("unicode_escape").encode("latin-1"))
    head, body = read_response(s)
    if head is None:
        print("NO RESPONSE")
    else:
        print(head)
        print()
        print(body.decode("utf-8", "replace"))
    print("CLOSED" if closed_within(s, 3.0) else "OPEN")


def cmd_slow(port, interval):
    s = connect(port)
    header = b"GET /healthz HTTP/1.1\r\nHost: x\r\n" + b"X-Slow: " + b"a" * 400 + b"\r\n\r\n"
    start = time.monotonic()
    received = b""
    s.settimeout(float(interval))
    try:
        for byte in header:
            s.send(bytes([byte]))
            try:
                chunk = s.recv(65536)
                if not chunk:
                    break
                received += chunk
            except (socket.timeout, TimeoutError):
                pass
    except (BrokenPipeError, ConnectionResetError):
        pass
    print("CUT_AFTER %.2f" % (time.monotonic() - start))
    print("RECEIVED " + (received.split(b"\r\n")[0].decode("latin-1") if received else "-"))


def cmd_pipeline(port):
    s = connect(port)
    one = b"GET /healthz HTTP/1.1\r\nHost: x\r\n\r\n"
    s.sendall(one + one)
    for _ in range(2):
        head, _ = read_response(s)
        print(head.split("\r\n")[0] if head else "NO RESPONSE")


def cmd_sequential(port):
    s = connect(port)
    for _ in range(2):
        s.sendall(b"GET /healthz HTTP/1.1\r\nHost: x\r\n\r\n")
        head, _ = read_response(s)
        print(head.split("\r\n")[0] if head else "NO RESPONSE")


def cmd_idle(port):
    s = connect(port)
    s.sendall(b"GET /healthz HTTP/1.1\r\nHost: x\r\n\r\n")
    read_response(s)
    start = time.monotonic()
    closed = closed_within(s, 20.0)
    print("IDLE_CLOSED_AFTER %.2f" % (time.monotonic() - start) if closed else "STILL_OPEN")


def cmd_cap(port, n):
    held = [connect(port) for _ in range(int(n))]
    time.sleep(0.2)  # let the server register them
    start = time.monotonic()
    s = connect(port)
    s.sendall(b"GET /healthz HTTP/1.1\r\nHost: x\r\n\r\n")
    head, _ = read_response(s)
    ms = (time.monotonic() - start) * 1000.0
    print(head.split("\r\n")[0] if head else "NO RESPONSE")
    for line in (head or "").split("\r\n"):
        if line.lower().startswith("retry-after:"):
            print("RETRY_AFTER " + line.split(":", 1)[1].strip())
    print("ANSWER_MS %.2f" % ms)
    for h in held:
        h.close()
    time.sleep(0.2)
    s2 = connect(port)
    s2.sendall(b"GET /healthz HTTP/1.1\r\nHost: x\r\n\r\n")
    head, _ = read_response(s2)
    print("AFTER " + (head.split("\r\n")[0] if head else "NO RESPONSE"))


def ws_frame(opcode, payload, fin=True):
    mask = os.urandom(4)
    first = (0x80 if fin else 0) | opcode
    n = len(payload)
    if n < 126:
        header = struct.pack("!BB", first, 0x80 | n)
    elif n < 65536:
        header = struct.pack("!BBH", first, 0x80 | 126, n)
    else:
        header = struct.pack("!BBQ", first, 0x80 | 127, n)
    masked = bytes(b ^ mask[i % 4] for i, b in enumerate(payload))
    return header + mask + masked


def ws_read_frame(s):
    def exact(k):
        data = b""
        while len(data) < k:
            chunk = s.recv(k - len(data))
            if not chunk:
                raise EOFError
            data += chunk
        return data
    b0, b1 = exact(2)
    n = b1 & 0x7F
    if n == 126:
        n = struct.unpack("!H", exact(2))[0]
    elif n == 127:
        n = struct.unpack("!Q", exact(8))[0]
    return b0 & 0x0F, exact(n)


def ws_wait_close(s):
    """Reads frames until a close; prints CLOSE <code>."""
    try:
        while True:
            opcode, payload = ws_read_frame(s)
            if opcode == 0x8:
                code = struct.unpack("!H", payload[:2])[0] if len(payload) >= 2 else 1005
                print("CLOSE %d %s" % (code, payload[2:].decode("utf-8", "replace")))
                return
            if opcode == 0x9:
                s.sendall(ws_frame(0xA, payload))
                print("PING")
                continue
            print("FRAME %d %s" % (opcode, payload[:200].decode("utf-8", "replace")))
    except (EOFError, ConnectionResetError, socket.timeout, TimeoutError):
        print("EOF")


def cmd_ws(port, path, case):
    s = connect(port)
    key = base64.b64encode(os.urandom(16)).decode()
    s.sendall(("GET %s HTTP/1.1\r\nHost: x\r\nUpgrade: websocket\r\nConnection: Upgrade\r\n"
               "Sec-WebSocket-Key: %s\r\nSec-WebSocket-Version: 13\r\n\r\n" % (path, key)).encode())
    data = b""
    while b"\r\n\r\n" not in data:
        chunk = s.recv(4096)
        if not chunk:
            print("NO UPGRADE")
            return
        data += chunk
    print(data.split(b"\r\n")[0].decode("latin-1"))
    if b" 101 " not in data.split(b"\r\n")[0]:
        return
    if case == "text":
        s.sendall(ws_frame(0x1, b'{"seq":1}'))
        opcode, payload = ws_read_frame(s)
        print("FRAME %d %s" % (opcode, payload.decode("utf-8", "replace")))
        s.sendall(ws_frame(0x8, struct.pack("!H", 1000)))
        ws_wait_close(s)
    elif case == "oversize":
        s.sendall(ws_frame(0x1, b"a" * (70 * 1024)))
        ws_wait_close(s)
    elif case == "badutf8":
        s.sendall(ws_frame(0x1, b'{"x":"\xff\xfe"}'))
        ws_wait_close(s)
    elif case == "binary":
        s.sendall(ws_frame(0x2, b"\x00\x01"))
        ws_wait_close(s)
    elif case == "ping":
        s.sendall(ws_frame(0x9, b"hi"))
        opcode, payload = ws_read_frame(s)
        print("FRAME %d %s" % (opcode, payload.decode()))
    elif case == "hold":
        s.settimeout(30)
        ws_wait_close(s)


def main():
    port = int(sys.argv[1])
    command, args = sys.argv[2], sys.argv[3:]
    handlers = {"send": cmd_send, "slow": cmd_slow, "pipeline": cmd_pipeline,
                "sequential": cmd_sequential, "idle": cmd_idle, "cap": cmd_cap, "ws": cmd_ws}
    handlers[command](port, *args)
    sys.stdout.flush()


if __name__ == "__main__":
    main()
