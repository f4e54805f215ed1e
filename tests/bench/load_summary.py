"""One table line per phase of an oltsm-load report (tests/bench/bench_load.sh)."""
import json
import sys

if sys.argv[1] == "--header":
    print("| run | robots × fps | offered/s | ok/s | ok p50 / p99 / max ms (p99 from the hand-over) "
          "| refused (status: n, p99 ms, p99 from the hand-over, with Retry-After) | client send lag p99 ms "
          "| machine stalls: n, max ms; p99 ms clear of them (ok; refused by status); kernel bursts: n, CPU ms; p99 ms clear of both "
          "| no answer | server CPU % | client CPU % | other CPU % (tasks; irq; steal) | server RSS MiB (peak) | localize p50 / p99 ms (server: queued, compute p50 / p99) "
          "| server-side ≤ 5 ms (class: n, share) |")
    print("|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|")
    sys.exit(0)
name, path = sys.argv[1], sys.argv[2]
for r in json.load(open(path)):
    f = r["frames"]
    ok = f["ok"]
    # "from the hand-over": the latency less the client's own lag before it
    # wrote the request (clients/load/recorder.h Sent).
    def handed(v):
        return f"{v['from_send']['p99_ms']:.1f}" if v.get("from_send", {}).get("count") else "–"

    refused = ", ".join(f"{s}: {v['count']}, {v.get('p99_ms', 0):.1f}, {handed(v)}, {v['retry_after']}"
                        for s, v in f["by_status"].items() if s not in ("200", "no_answer"))
    no_answer = f["by_status"].get("no_answer", {}).get("count", 0)
    okl = (f"{ok.get('p50_ms', 0):.1f} / {ok.get('p99_ms', 0):.1f} / {ok.get('max_ms', 0):.1f} "
           f"({handed(f['by_status'].get('200', {}))})" if ok["count"] else "–")
    lag = f.get("send_lag_ms", {})
    # Machine stalls (clients/load/stall_witness.h): the p99s of the requests in
    # flight during none, when the witness was real-time.
    hs = r.get("machine_stalls", {})
    stalls = "–"
    if hs.get("witness") == "SCHED_FIFO":
        clear = [f"{v['clear_of_stalls'].get('p99_ms', 0):.1f}" + ("" if s == "200" else f" ({s})")
                 for s, v in f["by_status"].items() if s != "no_answer" and v.get("clear_of_stalls", {}).get("count")]
        stalls = f"{hs['count']}, {hs['max_ms']:.0f}; " + ", ".join(clear)
        # and clear of the kernel's own bursts too (clients/load/kernel_witness.h)
        kw = r.get("kernel_work", {})
        if kw.get("witness", "off") != "off":
            machine = [f"{v['clear_of_machine'].get('p99_ms', 0):.1f}" + ("" if s == "200" else f" ({s})")
                       for s, v in f["by_status"].items()
                       if s != "no_answer" and v.get("clear_of_machine", {}).get("count")]
            stalls += f"; kernel bursts {kw['count']}, {kw['cpu_ms']:.0f} ms: " + ", ".join(machine)
    elif hs:
        stalls = f"{hs['count']}, {hs.get('max_ms', 0):.0f}; witness not real-time"
    srv = r.get("server", {})
    # What else the machine ran (clients/load/recorder.h MachineCpu): other
    # tasks' CPU (the kernel's threads, other processes), interrupts, steal.
    m = r.get("machine")
    other = f"{m['other_task_cpu_pct']:.1f}; {m['irq_cpu_pct']:.1f}; {m['steal_pct']:.1f}" if m else "–"
    loc = r.get("localize")
    locs = f"{loc['ok'].get('p50_ms', 0):.1f} / {loc['ok'].get('p99_ms', 0):.1f} ({loc['ok']['count']})" if loc else ""
    st = loc.get("server_timing") if loc else None
    if st:
        locs += "; " + ", ".join(f"{st[k].get('p50_ms', 0):.1f} / {st[k].get('p99_ms', 0):.1f}" for k in ("queued", "compute"))
    sl = r.get("server_latency", {})
    server_side = ", ".join(f"{c}: {v['count']:.0f}, {100 * v['le_ms'].get('5', 0):.1f} %" for c, v in sorted(sl.items()))
    print(f"| {name} {r['transport']} | {r['robots']} × {r['rate_per_robot']:g} | {r['offered_fps']:g} | "
          f"{r['ok_fps']:.0f} | {okl} | {refused or '–'} | {lag.get('p99_ms', 0):.1f} | {stalls} | {no_answer} | {srv.get('cpu_pct', 0):.0f} | "
          f"{r['client']['cpu_pct']:.1f} | {other} | {srv.get('rss_kib', 0) / 1024:.0f} ({srv.get('peak_rss_kib', 0) / 1024:.0f}) | {locs} | {server_side} |",
          flush=True)
