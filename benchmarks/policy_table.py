#!/usr/bin/env python3
"""Writes the policy table (markdown, stdout) from the runs of benchmarks/policy_table.sh:
OUT_DIR/<task>/<method>/{config.yaml, metrics.jsonl}.

Usage: policy_table.py OUT_DIR TASK... -- METHOD...

Per run and evaluation label (nfe1, nfe3, ... for the policy's own sampler, ddim_nfe10 for the
extra one): the best success rate over the in-training evaluations, the mean of the last three,
and the median milliseconds of a 5-candidate decision (the median over the evaluations of each
evaluation's median). Training time is the wall time of the run without its evaluations
(elapsed_s minus eval_s); a resumed run adds up its segments."""
import json
import os
import sys

args = sys.argv[1:]
if len(args) < 3 or "--" not in args:
    sys.exit("usage: policy_table.py OUT_DIR TASK... -- METHOD...")
out = args[0]
split = args.index("--")
tasks, methods = args[1:split], args[split + 1:]

SAMPLER = {"efficientflow": "euler", "noacc": "euler", "nonequi": "euler", "equicfm": "euler",
           "equimf": "meanflow", "equidiff": "ddpm", "dp_c": "ddpm"}


def read_run(path):
    metrics = os.path.join(path, "metrics.jsonl")
    if not os.path.exists(os.path.join(path, "checkpoints", "final.h5")):
        return None
    with open(metrics) as f:
        lines = [json.loads(line) for line in f if line.strip()]
    evals = [l for l in lines if "eval" in l]
    logs = [l for l in lines if "loss" in l]
    # elapsed_s restarts at 0 in a resumed process: add up the segments. An evaluation at step
    # s runs after the log line of step s, so it is inside the elapsed_s of later lines only.
    train_s, segments = 0.0, 1
    previous, included, pending = 0.0, 0.0, 0.0
    for l in lines:
        if "eval" in l:
            pending += l.get("eval_s", 0.0)
        elif "loss" in l:
            if l["elapsed_s"] < previous:
                train_s += previous - included
                segments += 1
                previous, included, pending = 0.0, 0.0, 0.0
            included += pending
            pending = 0.0
            previous = l["elapsed_s"]
    train_s += previous - included
    eval_s = sum(l.get("eval_s", 0.0) for l in evals)
    steps = logs[-1]["step"] if logs else 0
    labels = [k[len("success_"):] for k in evals[-1]["eval"] if k.startswith("success_")]
    # The policy's own sampler ("nfe5") before an extra one ("ddim_nfe10"), each by NFE.
    labels.sort(key=lambda l: ("_" in l, int(l.rsplit("nfe", 1)[1])))
    cells = {}
    for label in labels:
        rates = [l["eval"]["success_" + label] for l in evals]
        ms = sorted(l["eval"]["decision_ms_" + label] for l in evals)
        last = rates[-3:]
        cells[label] = {"max": max(rates), "last3": sum(last) / len(last),
                        "ms": ms[len(ms) // 2], "evals": len(rates)}
    return {"cells": cells, "labels": labels, "train_s": train_s, "eval_s": eval_s,
            "steps": steps, "segments": segments, "final_loss": logs[-1]["loss"] if logs else None,
            "eval_steps": [l["step"] for l in evals]}


def label_text(method, label):
    if label.startswith("ddim_nfe"):
        return "DDIM " + label[len("ddim_nfe"):]
    sampler = SAMPLER.get(method, "own sampler")
    return f"{sampler.upper() if sampler == 'ddpm' else sampler.capitalize()} {label[3:]}"


runs = {(t, m): read_run(os.path.join(out, t, m)) for t in tasks for m in methods}
print("\n## Success in simulation (one training seed; in-training evaluations of the EMA policy)\n")
any_run = next((r for r in runs.values() if r), None)
if any_run:
    print(f"Evaluations at steps {', '.join(str(s) for s in any_run['eval_steps'])}; success = "
          "max over these evaluations / mean of the last 3; ms = median milliseconds of one "
          "5-candidate decision.\n")
for task in tasks:
    print(f"\n### {task}\n")
    print("| method | sampler, NFE | success max | success mean of last 3 | ms per decision |")
    print("|---|---|---|---|---|")
    for method in methods:
        run = runs[(task, method)]
        if run is None:
            print(f"| {method} | not finished | | | |")
            continue
        for label in run["labels"]:
            c = run["cells"][label]
            print(f"| {method} | {label_text(method, label)} | {c['max']:.2f} | {c['last3']:.2f} | "
                  f"{c['ms']:.1f} |")

print("\n## Training cost (one thread per run, two runs side by side)\n")
print("| task | method | steps | training s (without evaluations) | steps/s | evaluation s | "
      "final loss |")
print("|---|---|---|---|---|---|---|")
for task in tasks:
    for method in methods:
        run = runs[(task, method)]
        if run is None:
            print(f"| {task} | {method} | not finished | | | | |")
            continue
        resumed = f" ({run['segments']} segments: resumed)" if run["segments"] > 1 else ""
        print(f"| {task} | {method} | {run['steps']} | {run['train_s']:.0f}{resumed} | "
              f"{run['steps'] / run['train_s']:.2f} | {run['eval_s']:.0f} | "
              f"{run['final_loss']:.4f} |")
