#!/usr/bin/env python3
"""The per-run table of benchmarks/results/one_step.md from the runs' metrics.jsonl: final
success per NFE (the trainer's end-of-run evaluation) and the last one-step diagnostics.
   benchmarks/one_step_table.py RUN_DIR...   (prints Markdown rows)"""
import json
import os
import sys


def last(lines, key):
    found = [l for l in lines if key in l]
    return found[-1] if found else None


def row(run):
    lines = [json.loads(l) for l in open(os.path.join(run, "metrics.jsonl")) if l.strip()]
    ev = last(lines, "eval")
    dg = last(lines, "diagnostics")
    loss = [l for l in lines if "loss" in l]
    success = ev["eval"] if ev else {}
    cells = [os.path.basename(run.rstrip("/"))]
    cells.append(" / ".join(f"{success.get(f'success_nfe{n}', float('nan')):.2f}" for n in (1, 3, 5)))
    if dg:
        d = dg["diagnostics"]
        t0 = min(d["t"], key=float)
        cells.append(f"{d['t'][t0]['bias']:.4f} + {d['t'][t0]['variance']:.4f}")
        cells.append(" / ".join(f"{d['nfe'][n]['error']:.4f}" for n in ("1", "3", "5") if n in d["nfe"]))
        cells.append(" / ".join(f"{d['nfe'][n]['spread']:.4f}" for n in ("1", "3", "5") if n in d["nfe"]))
        cells.append(" / ".join(f"{d['nfe'][n].get('gripper_error', float('nan')):.3f}"
                                for n in ("1", "3", "5") if n in d["nfe"]))
    else:
        cells += ["n/a"] * 4
    cells.append(f"{loss[-1]['elapsed_s'] / 60:.1f}" if loss else "n/a")
    return "| " + " | ".join(cells) + " |"


print("| run | success NFE 1 / 3 / 5 | one-step bias + variance (t = eps) | error NFE 1 / 3 / 5 | "
      "spread NFE 1 / 3 / 5 | gripper error NFE 1 / 3 / 5 | training min |")
print("|---|---|---|---|---|---|---|")
for run in sys.argv[1:]:
    print(row(run))
