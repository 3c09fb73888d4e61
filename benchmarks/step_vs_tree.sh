#!/bin/bash
# Alternates two built efflow trees on the main job's train step (policy_bench --cost) and a
# deployed decision (runtime_bench), then PyTorch's forward of the same UNet, ROUNDS times, one
# thread. Background processes matching STOP_PATTERN (default "sweep run-job") are stopped
# (SIGSTOP) for the duration.
#   benchmarks/step_vs_tree.sh OLD_TREE NEW_TREE RUN_DIR BUNDLE RECORDING [ROUNDS]
# RUN_DIR: a run of the main job's policy (policy_bench's argument); BUNDLE and RECORDING: an
# exported policy and recorded observations (runtime_bench's). Used for train_step.md and
# runtime.md.
set -euo pipefail
if [ $# -lt 5 ]; then
  echo "usage: $0 OLD_TREE NEW_TREE RUN_DIR BUNDLE RECORDING [ROUNDS]" >&2
  exit 2
fi
old=$1 new=$2 run=$3 bundle=$4 recording=$5 rounds=${6:-5}
here=$(cd "$(dirname "$0")" && pwd)
pids=$(pgrep -f "${STOP_PATTERN:-sweep run-job}" | tr '\n' ' ' || true)
[ -n "$pids" ] && kill -STOP $pids
trap '[ -n "$pids" ] && kill -CONT $pids' EXIT
sleep 5
echo "load before: $(cut -d' ' -f1-3 /proc/loadavg)"
export EFFLOW_NUM_THREADS=1
for round in $(seq 1 "$rounds"); do
  for tree in "$old" "$new"; do
    t=$("$tree/build/benchmarks/policy_bench" "$run" --cost --batch 64 --repeats 8 2>&1 |
      grep -E '"train_ms|"train_gflops|"decision_ms' | tr -d ' ,\n')
    d=$("$tree/build/benchmarks/runtime_bench" "$bundle" "$recording" --decisions 1000 2>&1 |
      grep '^decision ' | tr -s ' ')
    echo "round $round $tree | $t | $d"
  done
  echo "round $round torch: $(/usr/bin/python3 "$here/unet1d_peer_torch.py" --dims 16,32,64 \
    --cond-dim 32 --embed-dim 64 --action-dim 16 --infer-batch 40 --threads 1 --infer-only \
    --infer-repeats 500 2>&1 | tail -1)"
done
"$new/build/benchmarks/policy_bench" "$run" --cost --batch 64 --repeats 1 --peak 2>&1 |
  grep -A3 sgemm_peak
echo "load after: $(cut -d' ' -f1-3 /proc/loadavg)"
