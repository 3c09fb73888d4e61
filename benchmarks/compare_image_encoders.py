#!/usr/bin/python3
"""Runs benchmarks/image_encoder_bench --encoder cnn (efflow) and
benchmarks/image_encoder_peer_torch.py (PyTorch) in alternation, several rounds, the same flags,
and reports the median of each and the median ratios efflow / PyTorch (lower is better for
efflow). Alternating spreads machine noise over both.

    /usr/bin/python3 benchmarks/compare_image_encoders.py --rounds 3 -- --base-width 16 --threads 1
"""
import argparse
import datetime
import json
import os
import platform
import statistics
import sys

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(HERE)
sys.path.insert(0, HERE)
from compare_unet1d import run  # noqa: E402  (one JSON line from a program)


def main():
    p = argparse.ArgumentParser(description=__doc__)
    p.add_argument("--rounds", type=int, default=3)
    p.add_argument("--bench", default=os.path.join(ROOT, "build", "benchmarks", "image_encoder_bench"))
    p.add_argument("--out", default=None, help="write the raw runs and the summary as JSON")
    args, rest = p.parse_known_args()
    flags = [f for f in rest if f != "--"]
    ours, peer = [], []
    for r in range(args.rounds):
        ours.append(run([args.bench, "--encoder", "cnn"] + flags))
        peer.append(run([sys.executable, os.path.join(HERE, "image_encoder_peer_torch.py")] + flags))
        print(f"round {r + 1}/{args.rounds}: efflow train {ours[-1]['train_step_ms']:.1f} ms "
              f"infer {ours[-1]['infer_ms']:.2f} ms | torch train {peer[-1]['train_step_ms']:.1f} ms "
              f"infer {peer[-1]['infer_ms']:.2f} ms", file=sys.stderr)
    assert ours[0]["parameters"] == peer[0]["parameters"], "the two networks differ in size"
    med = lambda rows, k: statistics.median(row[k] for row in rows)
    summary = {
        "command": "/usr/bin/python3 benchmarks/compare_image_encoders.py " + " ".join(sys.argv[1:]),
        "date": datetime.date.today().isoformat(),
        "machine": platform.processor() or platform.machine(),
        "load_average_before": os.getloadavg()[0],
        "parameters": ours[0]["parameters"], "threads": ours[0]["threads"],
        "batch": ours[0]["batch"], "steps": ours[0]["steps"], "cameras": ours[0]["cameras"],
        "size": ours[0]["size"], "rounds": args.rounds,
        "efflow_train_step_ms": med(ours, "train_step_ms"),
        "torch_train_step_ms": med(peer, "train_step_ms"),
        "efflow_infer_ms": med(ours, "infer_ms"), "torch_infer_ms": med(peer, "infer_ms"),
        "train_ratio": statistics.median(o["train_step_ms"] / t["train_step_ms"] for o, t in zip(ours, peer)),
        "infer_ratio": statistics.median(o["infer_ms"] / t["infer_ms"] for o, t in zip(ours, peer)),
    }
    print(json.dumps(summary, indent=2))
    if args.out:
        with open(args.out, "w") as f:
            json.dump({"summary": summary, "efflow_runs": ours, "torch_runs": peer}, f, indent=2)


if __name__ == "__main__":
    main()
