#!/usr/bin/env python3
"""Formats the eval.json and metrics.jsonl of benchmarks/toy_table.sh runs as markdown."""
import json
import os
import sys

out = sys.argv[1]


def load(run):
    with open(os.path.join(out, run, "eval.json")) as f:
        ev = json.load(f)
    with open(os.path.join(out, run, "metrics.jsonl")) as f:
        last = [json.loads(line) for line in f][-1]
    return ev, last


print("# Toy distributions: objectives x NFE\n")
print("Measured by `bash benchmarks/toy_table.sh` (single thread, one run at a time). Sliced")
print("Wasserstein-2 distance to fresh ground truth (4000 samples, 128 projections; lower is")
print("better); velocity change = mean |u(t_{i+1}, x_{i+1}) - u(t_i, x_i)| along a 10-step")
print("sampling path in normalised units; training time of the whole run.\n")
print("## toy_mixture (six modes, MLP field, 4000 steps)\n")
print("| objective | SW NFE=1 | NFE=2 | NFE=5 | NFE=10 | NFE=100 | velocity change | train s |")
print("|---|---|---|---|---|---|---|---|")
for run in ["toy_cfm", "toy_fabo", "toy_consistency_fm", "toy_meanflow", "toy_ddpm"]:
    ev, last = load(run)
    sw = " | ".join(f"{v:.4f}" for v in ev["sliced_wasserstein"])
    print(f"| {ev['objective']} | {sw} | {ev['velocity_change']:.4f} | {last['elapsed_s']:.0f} |")
print("\n(ddpm is sampled with DDIM so every NFE can be measured.)\n")
print("## toy_rotated_mixture (4 training angles, FABO, UNet [32, 64] vs C8 UNet)\n")
print("| field | SW train angles NFE=1 | NFE=5 | SW held-out NFE=1 | NFE=5 | equivariance SW | train s |")
print("|---|---|---|---|---|---|---|")
for run, label in [("toy_rotated_fabo_plain", "unet1d + state_mlp"),
                   ("toy_rotated_fabo_equi", "equi_unet1d + state_equi (C8)")]:
    ev, last = load(run)
    sw = " | ".join(f"{v:.4f}" for v in ev["sliced_wasserstein"])
    held = " | ".join(f"{v:.4f}" for v in ev["heldout_sw"])
    print(f"| {label} | {sw} | {held} | {ev['equivariance_sw']:.4f} | {last['elapsed_s']:.0f} |")
print("\nThe equivariance SW compares two independent sample sets (samples for g.o against g")
print("applied to samples for o, worst over the 7 non-trivial rotations of C8), so even an exactly")
print("equivariant policy shows the sampling noise floor of two 1000-sample sets.")
