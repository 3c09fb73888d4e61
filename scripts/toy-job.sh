#!/usr/bin/env bash
# The toy job (the main job before policies met the simulator): build efflow, print the self-check summary
# (gradient checks and equivariance errors), train EfficientFlow (FABO) on the default toy task
# and evaluate it at 1, 2, 5 and 10 NFE, then measure the ConditionalUnet1D training step and
# 5-candidate inference at the reference scale ([64, 128, 256], batch 64, horizon 16).
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/build.sh
build/apps/efflow selfcheck
run_dir=runs/main-job/toy_fabo-$(date +%Y%m%d-%H%M%S)
build/apps/efflow train configs/experiments/toy_fabo.yaml --out "$run_dir"
build/apps/efflow eval "$run_dir" --nfe 1,2,5,10
build/benchmarks/unet1d_bench --dims 64,128,256 --batch 64 --horizon 16 --action-dim 10 \
  --cond-dim 128 --threads "$(nproc)"
