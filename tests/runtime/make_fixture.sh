#!/usr/bin/env bash
# The runtime tests' fixture, made with the README's deploy commands at a tiny scale: 3 lift D0
# demos, a 4-step EfficientFlow (CPU recipe) policy, `efflow export` with a recording of 40
# control steps of that bundle acting in lift (recording.txt, recording.txt.actions).
#   make_fixture.sh EFFLOW SOURCE_DIR OUT_DIR
set -euo pipefail
efflow=$1 source=$2 out=$3
rm -rf "$out" && mkdir -p "$out"
cd "$out"
"$efflow" collect --task lift --variant D0 --episodes 3 --seed 5 --out lift.hdf5 > /dev/null
"$efflow" train "$source/configs/experiments/bullet_state.yaml" task=lift_d0 \
  policy=efficientflow_cpu data.path=lift.hdf5 train.steps=4 train.warmup_steps=1 \
  train.log_every=2 eval.every=0 eval.episodes=1 eval.max_steps=8 --out run > /dev/null 2>&1
"$efflow" export run --out policy.efpb --recording recording.txt
