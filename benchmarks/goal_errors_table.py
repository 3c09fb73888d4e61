#!/usr/bin/python3
"""Distribution of the per-episode goal errors an evaluation recorded (Task::goal_errors, e.g.
push_t's block position and heading error), at each episode's end and where its reward was
best, per NFE, as a Markdown table.

    /usr/bin/python3 benchmarks/goal_errors_table.py RUN_DIR/eval.json [more eval.json ...]

Rows: one per (file, NFE, moment, measure) with min, quartiles, 90th percentile and max; the
columns `ok` say how many episodes are within the given thresholds of every measure at once.
"""
import argparse
import json
import sys


def quantile(values, q):
    """Linear interpolation between the sorted values (numpy's default)."""
    v = sorted(values)
    if not v:
        return float("nan")
    pos = q * (len(v) - 1)
    lo = int(pos)
    hi = min(lo + 1, len(v) - 1)
    return v[lo] + (v[hi] - v[lo]) * (pos - lo)


def main():
    p = argparse.ArgumentParser(description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("evals", nargs="+", help="eval.json files written by efflow eval")
    p.add_argument("--within", default="position_mm=5,heading_deg=5",
                   help="thresholds for the 'within' column, name=value,... (default %(default)s)")
    args = p.parse_args()
    within = {}
    for item in args.within.split(","):
        name, _, value = item.partition("=")
        try:
            within[name] = float(value)
        except ValueError:
            sys.exit(f"goal_errors_table: --within: '{item}' is not name=number")
    label = ", ".join(f"{k} <= {v:g}" for k, v in within.items())
    print(f"| eval | NFE | moment | measure | min | 25% | median | 75% | 90% | max | "
          f"episodes with {label} |")
    print("|---|---|---|---|---|---|---|---|---|---|---|")
    for path in args.evals:
        try:
            with open(path) as f:
                data = json.load(f)
        except (OSError, json.JSONDecodeError) as e:
            sys.exit(f"goal_errors_table: {path}: {e}")
        name = f"{data.get('task', '?')} {data.get('variant', '?')} ({data.get('checkpoint', '?')})"
        for result in data.get("results", []):
            episodes = result.get("episodes", [])
            for moment in ("final_errors", "best_errors"):
                per_episode = [e[moment] for e in episodes if moment in e]
                if not per_episode:
                    continue
                inside = sum(all(e.get(k, float("inf")) <= v for k, v in within.items())
                             for e in per_episode)
                for measure in per_episode[0]:
                    values = [e[measure] for e in per_episode]
                    cells = [min(values)] + [quantile(values, q) for q in (0.25, 0.5, 0.75, 0.9)]
                    cells.append(max(values))
                    print(f"| {name} | {result.get('nfe')} | {moment.split('_')[0]} | {measure} | "
                          + " | ".join(f"{c:.1f}" for c in cells)
                          + f" | {inside} of {len(per_episode)} |")


if __name__ == "__main__":
    main()
