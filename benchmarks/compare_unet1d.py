#!/usr/bin/python3
"""Runs benchmarks/unet1d_bench (efflow) and benchmarks/unet1d_peer_torch.py (PyTorch) in
alternation, several rounds, same flags, and reports the median of each and the median ratios
efflow / PyTorch (lower is better for efflow). Alternating spreads machine noise over both.

    /usr/bin/python3 benchmarks/compare_unet1d.py --rounds 5 --out benchmarks/results/unet1d.json
Extra flags after `--` go to both programs (e.g. -- --dims 64,128,256 --batch 64 --threads 2).
"""
import argparse
import datetime
import json
import os
import platform
import statistics
import subprocess
import sys

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(HERE)


def run(cmd):
    out = subprocess.run(cmd, check=True, capture_output=True, text=True).stdout
    return json.loads(out.strip().splitlines()[-1])


def main():
    p = argparse.ArgumentParser(description=__doc__)
    p.add_argument("--rounds", type=int, default=5)
    p.add_argument("--bench", default=os.path.join(ROOT, "build", "benchmarks", "unet1d_bench"))
    p.add_argument("--out", default=None, help="write the raw runs and the summary as JSON")
    args, rest = p.parse_known_args()
    flags = [f for f in rest if f != "--"]
    if not any(f.startswith("--threads") for f in flags):
        flags += ["--threads", "2"]
    ours, peer = [], []
    for r in range(args.rounds):
        ours.append(run([args.bench] + flags))
        peer.append(run([sys.executable, os.path.join(HERE, "unet1d_peer_torch.py")] + flags))
        print(f"round {r + 1}/{args.rounds}: efflow train {ours[-1]['train_step_ms']:.2f} ms "
              f"infer {ours[-1]['infer_ms']:.3f} ms | torch train {peer[-1]['train_step_ms']:.2f} ms "
              f"infer {peer[-1]['infer_ms']:.3f} ms", file=sys.stderr)
    assert ours[0]["params"] == peer[0]["params"], "the two networks differ in parameter count"
    med = lambda rows, k: statistics.median(row[k] for row in rows)
    summary = {
        "command": "/usr/bin/python3 benchmarks/compare_unet1d.py " + " ".join(sys.argv[1:]),
        "date": datetime.date.today().isoformat(),
        "machine": platform.processor() or platform.machine(),
        "params": ours[0]["params"], "threads": ours[0]["threads"], "dims": ours[0]["dims"],
        "batch": ours[0]["batch"], "rounds": args.rounds,
        "efflow_train_step_ms": med(ours, "train_step_ms"),
        "torch_train_step_ms": med(peer, "train_step_ms"),
        "efflow_infer_ms": med(ours, "infer_ms"), "torch_infer_ms": med(peer, "infer_ms"),
        "train_ratio": statistics.median(o["train_step_ms"] / t["train_step_ms"] for o, t in zip(ours, peer)),
        "infer_ratio": statistics.median(o["infer_ms"] / t["infer_ms"] for o, t in zip(ours, peer)),
        "efflow_train_gflops": med(ours, "train_gflops"), "efflow_infer_gflops": med(ours, "infer_gflops"),
        "sgemm_gflops": med(ours, "sgemm_gflops"),
    }
    print(json.dumps(summary, indent=2))
    if args.out:
        with open(args.out, "w") as f:
            json.dump({"summary": summary, "efflow_runs": ours, "torch_runs": peer}, f, indent=2)


if __name__ == "__main__":
    main()
