#!/usr/bin/env bash
# Copies the small files of a sweep directory (manifest, job states, each finished run's config,
# metrics, eval.json and run.json; no checkpoints, logs or unfinished runs) to OUT, so that a sweep's
# results can be committed and outlive the machine:
#   bash scripts/archive-sweep.sh runs/sweeps/ablation_state benchmarks/results/ablation_state/sweep
# `efflow report OUT` reads the copy as it reads the sweep. To take the sweep up again on
# another machine, copy OUT back to the sweep directory and run the sweep command: the finished
# jobs are skipped, the others start from their beginning.
set -euo pipefail
if [[ $# -ne 2 ]]; then
  echo "usage: $0 SWEEP_DIR OUT" >&2
  exit 2
fi
dir=${1%/}
out=${2%/}
if [[ ! -f "$dir/sweep.json" ]]; then
  echo "archive-sweep: $dir: not a sweep directory (no sweep.json)" >&2
  exit 2
fi
# Written next to OUT and moved into place at the end: an interrupted copy leaves OUT as it was.
tmp="$out.tmp.$$"
rm -rf "$tmp"
mkdir -p "$tmp/jobs" "$tmp/runs"
trap 'rm -rf "$tmp"' EXIT
cp "$dir/sweep.json" "$dir/sweep.yaml" "$tmp/"
count=0
for done_marker in "$dir"/jobs/*.done; do
  [[ -e "$done_marker" ]] || continue
  job=$(basename "$done_marker" .done)
  cp "$done_marker" "$tmp/jobs/"
  mkdir -p "$tmp/runs/$job"
  for f in config.yaml metrics.jsonl eval.json run.json; do
    if [[ -f "$dir/runs/$job/$f" ]]; then cp "$dir/runs/$job/$f" "$tmp/runs/$job/"; fi
  done
  count=$((count + 1))
done
rm -rf "$out"
mv "$tmp" "$out"
trap - EXIT
echo "archive-sweep: $count finished jobs of $dir -> $out"
