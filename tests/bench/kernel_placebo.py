"""Whether a phase's kernel-work bursts hold its tail (docs/LOAD.md "Kernel work").

kernel_placebo.py LOAD.json SPANS.csv [PHASE]

For every status: the p99 of all answers, of those whose span (scheduled
send to answer) overlaps no burst window of the phase's `kernel_work`, and
of those clear of the same windows shifted by 130, 260 and 390 ms. The
shifted windows exclude about as many answers; if the bursts hold the tail,
only the real windows take it away. The JSON lists a phase's first 50
windows: a longer phase is judged on its first 50 windows' span only.
"""
import csv
import json
import sys


def p99(values):
    values = sorted(values)
    return values[int(len(values) * 0.99)] if values else 0.0


def main():
    report, spans = sys.argv[1], sys.argv[2]
    phase = int(sys.argv[3]) if len(sys.argv) > 3 else 0
    ph = json.load(open(report))[phase]
    kw = ph.get("kernel_work", {})
    windows = [(w["at_s"] * 1000, w["at_s"] * 1000 + w["ms"]) for w in kw.get("windows", [])]
    if not windows:
        print("no kernel-work windows in this phase")
        return
    horizon = float("inf") if kw["count"] <= len(windows) else windows[-1][1]
    rows = [(float(r["scheduled_ms"]), float(r["latency_ms"]), r["status"])
            for r in csv.DictReader(open(spans)) if int(r["phase"]) == phase]
    rows = [r for r in rows if r[0] <= horizon]
    print(f"phase {phase}: {kw['count']} bursts, {kw['cpu_ms']:.0f} ms of CPU; "
          f"{len(rows)} answers" + ("" if horizon == float("inf") else f" up to {horizon / 1000:.1f} s"))
    for status in sorted({r[2] for r in rows}):
        mine = [r for r in rows if r[2] == status]
        line = [f"{status}: n {len(mine)}, p99 {p99([l for _, l, _ in mine]):.1f} ms"]
        for shift in (0, 130, 260, 390):
            moved = [(a + shift, b + shift) for a, b in windows]
            clear = [l for s, l, _ in mine if not any(a <= s + l and s <= b for a, b in moved)]
            name = "clear of the bursts" if shift == 0 else f"shifted {shift} ms"
            line.append(f"{name}: {100.0 * len(clear) / len(mine):.1f} %, p99 {p99(clear):.1f}")
        print(" | ".join(line))


if __name__ == "__main__":
    main()
