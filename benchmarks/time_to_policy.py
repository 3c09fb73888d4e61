#!/usr/bin/env python3
"""Time to policy from training runs' metrics.jsonl: the success of each evaluation during
training against its step, epoch and wall time, and the first evaluation that reached a
success threshold at each NFE.

    python3 benchmarks/time_to_policy.py RUN_DIR [RUN_DIR ...] [--threshold 0.9] [--data-below X]

--data-below X also names the first logged step whose `data` loss term fell below X (the end
of a plateau of the loss, e.g. 0.15 for EfficientFlow's rotation plateau on stack D1).

Wall time is the `elapsed_s` of the loss line at the evaluation's step (the trainer's clock
from the empty run directory, earlier evaluations included); the evaluation's own seconds
(`eval_s`) are added, so the time is that of a policy in hand.
"""
import argparse
import json
import pathlib
import sys


def read_run(run_dir):
    path = pathlib.Path(run_dir) / "metrics.jsonl"
    if not path.exists():
        sys.exit(f"{path}: no such file (expected an efflow run directory)")
    elapsed, data, evals = {}, {}, []
    for number, line in enumerate(path.read_text().splitlines(), 1):
        try:
            row = json.loads(line)
        except json.JSONDecodeError as error:
            sys.exit(f"{path}:{number}: not JSON ({error})")
        if "eval" in row:
            evals.append(row)
        elif "elapsed_s" in row:
            if elapsed and row["elapsed_s"] < elapsed[max(elapsed)]:
                # A resumed process starts its clock again (efflow report adds the segments
                # up); a wall time from the empty run directory is not defined then.
                sys.exit(f"{path}:{number}: elapsed_s restarts: a resumed run has no single "
                         "wall time (expected a run trained in one go)")
            elapsed[row["step"]] = row["elapsed_s"]
            if "data" in row:
                data[row["step"]] = row["data"]
    rows = []
    for row in evals:
        success = {int(key[len("success_nfe"):]): value
                   for key, value in row["eval"].items() if key.startswith("success_nfe")}
        wall = elapsed.get(row["step"])
        minutes = None if wall is None else (wall + row.get("eval_s", 0.0)) / 60.0
        rows.append({"step": row["step"], "epoch": row.get("epoch"), "minutes": minutes,
                     "success": success})
    return rows, data


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("runs", nargs="+", help="run directories of efflow train")
    parser.add_argument("--threshold", type=float, default=0.9)
    parser.add_argument("--data-below", type=float, default=None)
    args = parser.parse_args()
    for run_dir in args.runs:
        rows, data = read_run(run_dir)
        if not rows:
            print(f"## {run_dir}\n\nno evaluation yet\n")
            continue
        nfes = sorted({nfe for row in rows for nfe in row["success"]})
        print(f"## {run_dir}\n")
        print("| step | epoch | wall min | " + " | ".join(f"NFE {n}" for n in nfes) + " |")
        print("|---" * (3 + len(nfes)) + "|")
        for row in rows:
            cells = [str(row["step"]),
                     "" if row["epoch"] is None else f"{row['epoch']:.0f}",
                     "" if row["minutes"] is None else f"{row['minutes']:.1f}"]
            cells += [f"{row['success'].get(n, float('nan')):.2f}" for n in nfes]
            print("| " + " | ".join(cells) + " |")
        print()
        for n in nfes:
            first = next((row for row in rows if row["success"].get(n, 0) >= args.threshold), None)
            best = max(rows, key=lambda row: row["success"].get(n, 0))
            reached = ("not reached" if first is None else f"step {first['step']}" +
                       ("" if first["minutes"] is None else f", {first['minutes']:.1f} min"))
            print(f"- NFE {n}: >= {args.threshold:.2f} {reached}; best "
                  f"{best['success'].get(n, 0):.2f} at step {best['step']}; mean of the last 3 "
                  f"{sum(row['success'].get(n, 0) for row in rows[-3:]) / len(rows[-3:]):.2f}")
        if args.data_below is not None:
            below = next((step for step in sorted(data) if data[step] < args.data_below), None)
            print(f"- data term below {args.data_below}: " +
                  ("never" if below is None else f"first at step {below}"))
        print()


if __name__ == "__main__":
    main()
