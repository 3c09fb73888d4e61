#!/usr/bin/env bash
# The main job, end to end on a fresh machine: build efflow, print the self-check summary
# (gradient checks and equivariance errors), then measure the ConditionalUnet1D training step and
# 5-candidate inference at the reference scale ([64, 128, 256], batch 64, horizon 16).
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/build.sh
build/apps/efflow selfcheck
build/benchmarks/unet1d_bench --dims 64,128,256 --batch 64 --horizon 16 --action-dim 10 \
  --cond-dim 128 --threads 2
