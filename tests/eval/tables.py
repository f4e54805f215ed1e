#!/usr/bin/env python3
"""Renders the reports of `oltsm eval` (BUILD/eval/*.json) as the tables of
docs/EVALUATION.md, between <!-- eval:begin --> and <!-- eval:end -->.
   usage: tables.py REPORT_DIR docs/EVALUATION.md"""
import glob
import json
import os
import sys

report_dir, doc_path = sys.argv[1], sys.argv[2]
ORDER = ["hallway", "hospital", "tum"]
METHODS = [("oltsm", "ours"), ("oltsm_heading_withheld", "ours, heading withheld"),
           ("xview", "X-View"), ("histogram", "Guo et al. histogram")]
PAPER_AUC = {"LH1": 0.59, "LH2": 0.92, "LH3": 0.83, "LH4": 0.86}  # paper: viewpoint/time/illumination/pedestrians


def key(path):
    name = os.path.basename(path)[:-5]
    return (ORDER.index(name) if name in ORDER else len(ORDER), name)


def f(v, digits=3):
    return "—" if v is None else f"{v:.{digits}f}"


reports = [(os.path.basename(p)[:-5], json.load(open(p))) for p in sorted(glob.glob(report_dir + "/*.json"), key=key)]
out = []
out.append("### Mapping (base session, in process)\n")
out.append("| run | base | frames | nodes | components | true objects | node precision | object recall | duplicate rate "
           "| layout RMSE (m) | export bytes | memory bytes | grid bytes | grid PNG bytes | mapping ms/frame |")
out.append("|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|")
for name, r in reports:
    m = r["mapping"]
    out.append(f"| {name} | {r['base']} | {m['frames']} | {m['nodes']} | {m['components']} | {m['true_objects']} "
               f"| {f(m['node_precision'])} | {f(m['object_recall'])} | {f(m['duplicate_rate'])} | {f(m['layout_rmse_m'], 2)} "
               f"| {m['export_bytes']} | {m['memory_bytes']} | {m['grid_bytes']} | {m['grid_png_bytes'] if m['grid_png_bytes'] is not None else '—'} "
               f"| {f(m['mapping_ms_per_frame'], 2)} |")
out.append("")
for name, r in reports:
    loc = r["localization"]
    sessions = list(loc["oltsm"].keys())
    out.append(f"### {name}: AP (AUC) / success rate at the base-session threshold, radius {r.get('success_radius_m', 2.0)} m\n")
    header = "| session | queries (place in map) | " + " | ".join(label for _, label in METHODS) + " | ours vs best baseline (AP) | median error ours (m) | paper AUC |"
    out.append(header)
    out.append("|---" * (len(METHODS) + 5) + "|")
    for s in sessions:
        cells = []
        for mkey, _ in METHODS:
            x = loc.get(mkey, {}).get(s)
            cells.append("—" if x is None else f"{x['auc']:.3f} / {x['success_rate']:.3f}")
        ours = loc["oltsm"][s]["auc"]
        best = max([loc[m][s]["auc"] for m in ("xview", "histogram") if s in loc.get(m, {})] or [0.0])
        verdict = "win" if ours > best + 1e-9 else ("tie" if abs(ours - best) <= 1e-9 else "**loss**")
        q = loc["oltsm"][s]
        out.append(f"| {s} | {q['queries']} ({q['queries_in_map']}) | " + " | ".join(cells) +
                   f" | {verdict} ({ours:.3f} vs {best:.3f}) | {f(q['median_position_error_m'], 2)} | {PAPER_AUC.get(s, '—') if name == 'hallway' else '—'} |")
    out.append("")
    out.append(f"Operating thresholds ({name}, chosen on {r['base']}'s own windows, precision ≥ 0.95):\n")
    out.append("| method | threshold | base windows | base precision | base recall (success) | base AP | target met |")
    out.append("|---|---|---|---|---|---|---|")
    for mkey, label in METHODS:
        p = r["parameters"].get(mkey)
        if p is None:
            continue
        out.append(f"| {label} | {f(p['threshold'])} | {p.get('base_windows', '—')} | {f(p['base_precision'])} "
                   f"| {f(p['base_recall'])} | {f(p.get('base_auc'))} | {'yes' if p['threshold_target_met'] else 'no'} |")
    out.append("")
    out.append(f"Median time per query ({name}, ms; descriptor = query walks, matching = candidates + scoring, "
               "verification = the rest; baselines: one call, all under matching):\n")
    out.append("| method | descriptor | matching | verification | total |")
    out.append("|---|---|---|---|---|")
    for mkey, label in METHODS:
        rows = list(loc.get(mkey, {}).values())
        if not rows:
            continue
        def med(k):
            vals = sorted(x["timing_ms"][k] for x in rows if x["timing_ms"][k] is not None)
            return vals[len(vals) // 2] if vals else None
        out.append(f"| {label} | {f(med('descriptor'), 2)} | {f(med('matching'), 2)} | {f(med('verification'), 2)} | {f(med('total'), 2)} |")
    out.append("")
    out.append(f"![{name} PR curves](eval/{name}.pr.svg)\n")
machines = sorted({r["machine"] for _, r in reports})
out.append("Machine: " + "; ".join(machines))

doc = open(doc_path).read()
begin, end = "<!-- eval:begin -->", "<!-- eval:end -->"
if begin not in doc or end not in doc:
    sys.exit(f"{doc_path} has no {begin} ... {end} markers")
head, rest = doc.split(begin, 1)
_, tail = rest.split(end, 1)
open(doc_path, "w").write(head + begin + "\n" + "\n".join(out) + "\n" + end + tail)
