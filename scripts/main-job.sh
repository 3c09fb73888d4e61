#!/usr/bin/env bash
# The main job, end to end at small scale on a fresh machine (after scripts/install-deps.sh):
# build efflow, collect 112 scripted demonstrations of stack D1 (101 in mask/train), train
# EfficientFlow (C8-equivariant state policy, FABO, Euler) from low-dim state with the CPU
# recipe policy=efficientflow_cpu (clean-action prediction, time embedding scale 1:
# benchmarks/results/one_step.md), evaluate 50 episodes at NFE 1 and 3 with seeds disjoint from
# the demonstrations', and print the success rates and the path of a video.
#   MAIN_JOB_STEPS=N          training steps (default 6000)
#   MAIN_JOB_EPISODES=N       demonstrations to collect (default 112)
#   MAIN_JOB_EVAL_EPISODES=N  evaluation episodes (default 50)
#   MAIN_JOB_DIR=DIR          where data/ and runs/ go (default: the repository root)
#   EFFLOW_BIN=PATH           an efflow binary to use instead of building one
#   EFFLOW_NUM_THREADS=N      threads and episode workers (default: every core)
# (tests/train/main_job_test.cc runs this script at a tiny scale with these.)
set -euo pipefail
# A relative EFFLOW_BIN is relative to where the script was started.
if [[ -n "${EFFLOW_BIN:-}" && "$EFFLOW_BIN" == */* ]]; then EFFLOW_BIN=$(realpath "$EFFLOW_BIN"); fi
cd "$(dirname "$0")/.."
repo=$(pwd)
if [[ -z "${EFFLOW_BIN:-}" ]]; then
  bash scripts/build.sh
  efflow=$repo/build/apps/efflow
else
  efflow=$EFFLOW_BIN
fi
threads=${EFFLOW_NUM_THREADS:-$(nproc)}
eval_episodes=${MAIN_JOB_EVAL_EPISODES:-50}
# The trainer's own evaluation at the end (it picks checkpoints/best.h5): 10 episodes at most.
train_eval_episodes=$((eval_episodes < 10 ? eval_episodes : 10))
mkdir -p "${MAIN_JOB_DIR:-$repo}"
cd "${MAIN_JOB_DIR:-$repo}"
mkdir -p data
# collect writes the file only once it is complete, so a stopped collection leaves none.
if [[ ! -f data/stack_d1.hdf5 ]]; then
  "$efflow" collect --task stack --variant D1 --episodes "${MAIN_JOB_EPISODES:-112}" --seed 1 \
    --workers "$threads" --out data/stack_d1.hdf5
fi
# The learning rate held high (2e-3, a cosine spread over 60000 steps of which the run is the
# start) and each batch in two data-parallel shards, one per core: benchmarks/results/policy.md.
run_dir=$("$efflow" --threads "$threads" train "$repo/configs/experiments/bullet_state.yaml" \
  task=stack_d1 policy=efficientflow_cpu \
  train.steps="${MAIN_JOB_STEPS:-6000}" train.lr=2e-3 train.schedule_steps=60000 \
  train.data_parallel=2 eval.every=0 eval.episodes="$train_eval_episodes" 'eval.nfe=[1]' |
  tail -n 1)
# efflow eval prints one summary line per NFE on stderr and eval.json on stdout.
"$efflow" --threads "$threads" eval "$run_dir" --episodes "$eval_episodes" \
  --nfe 1,3 --workers "$threads" --video "$run_dir/videos" > /dev/null
# The policy as one file for the runtime (README, "Deploy a policy").
"$efflow" export "$run_dir" --out "$run_dir/policy.efpb" > /dev/null
echo "run directory: $run_dir (eval.json, metrics.jsonl, checkpoints/, policy.efpb)"
# One video per NFE and first episode, named by its outcome: nfe1_episode0_success.mp4, ...
echo "video: $(ls "$run_dir"/videos/nfe1_episode0_*.mp4)"
