#!/usr/bin/env python3
"""Writes benchmarks/results/toy.md whole (tables and findings) from the runs of
benchmarks/toy_table.sh: OUT_DIR/<experiment>/seed<S>/{eval.json, metrics.jsonl}.
Every cell is mean +- std over the seeds found (sample std, n - 1)."""
import json
import math
import os
import sys

out = sys.argv[1]
MIXTURE = ["toy_cfm", "toy_fabo", "toy_consistency_fm", "toy_meanflow", "toy_ddpm"]
ROTATED = [("toy_rotated_fabo_plain", "unet1d [32, 64] + state_mlp"),
           ("toy_rotated_fabo_equi_c1", "equi_unet1d [16, 32] + state_equi over C1"),
           ("toy_rotated_fabo_equi", "equi_unet1d [16, 32] + state_equi over C8")]


def runs(exp):
    base = os.path.join(out, exp)
    found = []
    for name in sorted(os.listdir(base)):
        path = os.path.join(base, name)
        if not os.path.exists(os.path.join(path, "eval.json")):
            continue
        with open(os.path.join(path, "eval.json")) as f:
            ev = json.load(f)
        with open(os.path.join(path, "metrics.jsonl")) as f:
            last = [json.loads(line) for line in f][-1]
        found.append((ev, last))
    if not found:
        sys.exit(f"toy_table.py: no finished run in {base}")
    return found


def stats(values):
    n = len(values)
    mean = sum(values) / n
    std = math.sqrt(sum((v - mean) ** 2 for v in values) / (n - 1)) if n > 1 else float("nan")
    return mean, std


def cell(values, digits=3):
    mean, std = stats(values)
    return f"{mean:.{digits}f} ± {std:.{digits}f}"


def column(found, key, index=None):
    return [ev[key][index] if index is not None else ev[key] for ev, _ in found]


def differs(a, b):
    """Whether two seed samples differ by more than twice the combined standard error."""
    (ma, sa), (mb, sb) = stats(a), stats(b)
    se = math.sqrt(sa ** 2 / len(a) + sb ** 2 / len(b))
    return abs(ma - mb) > 2 * se


mixture = {exp: runs(exp) for exp in MIXTURE}
rotated = {exp: runs(exp) for exp, _ in ROTATED}
seeds = len(mixture["toy_fabo"])
nfe = mixture["toy_fabo"][0][0]["nfe"]

print("# Toy distributions: objectives x NFE\n")
print(f"Generated whole by `bash benchmarks/toy_table.sh` (the command, date, commit and machine")
print(f"load are in the comment above); {seeds} training seeds per row, each cell mean ± std over")
print("the seeds. Single thread, one run at a time. Evaluation noise is the same for every run")
print("(eval.seed 1).\n")
print("- SW: sliced Wasserstein-2 distance to fresh ground truth (4000 samples, 128 projections;")
print("  lower is better).")
print("- Velocity change: mean over steps and samples of |v_{i+1} - v_i| with")
print("  v_i = (x_{i+1} - x_i) / (t_{i+1} - t_i) taken from the sampler's own states along a")
print("  10-step path (path time 0 = noise, 1 = data), so it means the same for flows, MeanFlow")
print("  and DDIM (0 for a straight path); normalised action units.")
print("- Train s: wall time of the whole training run.\n")
print("## toy_mixture (six modes, MLP field [256, 256, 256], 4000 steps)\n")
print("| objective | " + " | ".join(f"SW NFE={n}" for n in nfe) + " | velocity change | train s |")
print("|---" * (len(nfe) + 3) + "|")
for exp in MIXTURE:
    found = mixture[exp]
    sws = " | ".join(cell(column(found, "sliced_wasserstein", i)) for i in range(len(nfe)))
    train_s = [last["elapsed_s"] for _, last in found]
    print(f"| {found[0][0]['objective']} | {sws} | {cell(column(found, 'velocity_change'))} | "
          f"{stats(train_s)[0]:.0f} |")
print("\nddpm is sampled with DDIM (eta 0, trailing timestep spacing: the first step is at")
print("k = 99, pure noise), so every NFE can be measured.\n")

rot_nfe = rotated["toy_rotated_fabo_equi"][0][0]["nfe"]
dist = rotated["toy_rotated_fabo_equi"][0][0]["heldout_orbit_distance_deg"]
group = rotated["toy_rotated_fabo_equi"][0][0]["heldout_group_order"]
print("## toy_rotated_mixture (4 training angles, FABO, 2000 steps)\n")
print(f"Held-out angles are placed away from the C{group} orbit of every training angle: their")
print(f"distance to the nearest training angle + k * {360 // group} degrees is "
      + ", ".join(f"{d:.1f}" for d in dist) + " degrees")
print("(eval.json: heldout_orbit_distance_deg), so an exactly equivariant field does not see them")
print("as rotated training inputs. The C1 row is the like-for-like baseline of the C8 row: the")
print("same code, widths and parameter count per group slice over the trivial group (an")
print("ordinary MLP encoder and UNet); C8 runs 8 slices, about 8x the compute. The unet1d row is")
print("the independent plain implementation.\n")
print("| field | params | " + " | ".join(f"SW train NFE={n}" for n in rot_nfe) + " | "
      + " | ".join(f"SW held-out NFE={n}" for n in rot_nfe) + " | equivariance SW | train s |")
print("|---" * (2 * len(rot_nfe) + 4) + "|")
for exp, label in ROTATED:
    found = rotated[exp]
    sw = " | ".join(cell(column(found, "sliced_wasserstein", i)) for i in range(len(rot_nfe)))
    held = " | ".join(cell([ev["heldout_sw"][i] for ev, _ in found]) for i in range(len(rot_nfe)))
    train_s = [last["elapsed_s"] for _, last in found]
    print(f"| {label} | {found[0][0]['parameters']} | {sw} | {held} | "
          f"{cell(column(found, 'equivariance_sw'))} | {stats(train_s)[0]:.0f} |")
print("\nThe equivariance SW compares two independent sample sets (samples for g.o against g")
print("applied to samples for o, worst over the 7 non-trivial rotations of C8), so even an exactly")
print("equivariant policy shows the sampling noise floor of two 1000-sample sets.\n")

# Findings, computed from the numbers above (differences within 2 combined standard errors
# are called level).
print("## Findings (computed from the tables by toy_table.py)\n")


def compare(name_a, a, name_b, b, what):
    ma, mb = stats(a)[0], stats(b)[0]
    if not differs(a, b):
        return f"{what}: {name_a} {ma:.3f} and {name_b} {mb:.3f} are level (within 2 standard errors)"
    better = name_a if ma < mb else name_b
    return f"{what}: {name_a} {ma:.3f} vs {name_b} {mb:.3f}; {better} is lower"


def sw(exp, i, table=mixture):
    return column(table[exp], "sliced_wasserstein", i)


for i, n in enumerate(nfe):
    if n in (1, 2, 5):
        print("- " + compare("fabo", sw("toy_fabo", i), "cfm", sw("toy_cfm", i), f"SW at NFE {n}") + ".")
vc_f, vc_c = column(mixture["toy_fabo"], "velocity_change"), column(mixture["toy_cfm"], "velocity_change")
print("- " + compare("fabo", vc_f, "cfm", vc_c, "Velocity change") +
      f" (fabo / cfm = {stats(vc_f)[0] / stats(vc_c)[0]:.2f}; the paper expects FABO straighter).")
best1 = min(MIXTURE, key=lambda e: stats(sw(e, 0))[0])
print(f"- Lowest SW at NFE 1: {mixture[best1][0][0]['objective']} "
      f"({cell(sw(best1, 0))}).")
for exp, label in ROTATED:
    found = rotated[exp]
    train = column(found, "sliced_wasserstein", 0)
    held = [ev["heldout_sw"][0] for ev, _ in found]
    gap = stats(held)[0] - stats(train)[0]
    print(f"- {label}: held-out minus training SW at NFE 1 = {gap:+.3f} "
          f"({cell(held)} vs {cell(train)}).")
held_c1 = [ev["heldout_sw"][0] for ev, _ in rotated["toy_rotated_fabo_equi_c1"]]
held_c8 = [ev["heldout_sw"][0] for ev, _ in rotated["toy_rotated_fabo_equi"]]
print("- " + compare("C8", held_c8, "C1", held_c1, "Held-out SW at NFE 1, like for like") + ".")
if seeds < 3:
    print(f"\nOnly {seeds} seed(s): the spread is not meaningful.")
