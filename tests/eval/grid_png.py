#!/usr/bin/env python3
"""Grid bytes of DESIGN §7: the world's bounding box plus 1 m at 5 cm, 1 byte
per cell (walls rasterized as occupied), and the size of that grid as a PNG
(8-bit grey, zlib level 9, filter 0). Writes mapping.grid_png_bytes into the
report.   usage: grid_png.py world.json report.json"""
import json
import struct
import sys
import zlib

world = json.load(open(sys.argv[1]))
report_path = sys.argv[2]
report = json.load(open(report_path))
cell = 0.05
if "bounds" in world:
    lo = (world["bounds"]["min"]["x"], world["bounds"]["min"]["y"])
    hi = (world["bounds"]["max"]["x"], world["bounds"]["max"]["y"])
else:
    # No declared floor plan (the converters): the static objects of the base
    # session (an AV2 dataset holds logs from different cities).
    static = [o for o in world["objects"] if not o.get("dynamic")]
    of_base = [o for o in static if report["base"] in o.get("sessions", [])]
    pts = [(o["position"]["x"], o["position"]["y"]) for o in (of_base or static)]
    lo = (min(p[0] for p in pts), min(p[1] for p in pts))
    hi = (max(p[0] for p in pts), max(p[1] for p in pts))
x0, y0 = lo[0] - 1.0, lo[1] - 1.0
import math
nx = math.ceil((hi[0] - lo[0] + 2.0) / cell)
ny = math.ceil((hi[1] - lo[1] + 2.0) / cell)
grid = bytearray(nx * ny)
for w in world.get("walls", []):
    if w.get("level", 0) != 0:
        continue
    ax, ay, bx, by = w["a"]["x"], w["a"]["y"], w["b"]["x"], w["b"]["y"]
    n = max(1, int(math.hypot(bx - ax, by - ay) / (cell / 2)))
    for k in range(n + 1):
        x = ax + (bx - ax) * k / n
        y = ay + (by - ay) * k / n
        i, j = int((x - x0) / cell), int((y - y0) / cell)
        if 0 <= i < nx and 0 <= j < ny:
            grid[j * nx + i] = 255
raw = b"".join(b"\x00" + bytes(grid[j * nx:(j + 1) * nx]) for j in range(ny))


def chunk(kind, payload):
    return struct.pack(">I", len(payload)) + kind + payload + struct.pack(">I", zlib.crc32(kind + payload) & 0xFFFFFFFF)


png = b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", struct.pack(">IIBBBBB", nx, ny, 8, 0, 0, 0, 0)) + \
    chunk(b"IDAT", zlib.compress(raw, 9)) + chunk(b"IEND", b"")
report["mapping"]["grid_bytes"] = nx * ny
report["mapping"]["grid_png_bytes"] = len(png)
json.dump(report, open(report_path, "w"), indent=2)
print(f"   grid {nx}x{ny} = {nx * ny} bytes, PNG {len(png)} bytes")
