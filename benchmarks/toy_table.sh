#!/usr/bin/env bash
# Trains and evaluates every toy experiment and writes benchmarks/results/toy.md:
# objectives x NFE {1, 2, 5, 10, 100} on toy_mixture (sliced Wasserstein-2, velocity change at
# 10 steps, training time), and the plain vs C8-equivariant UNet on toy_rotated_mixture with 4
# training angles. Runs single-threaded (one run at a time). Usage, from the repository root
# after scripts/build.sh:  bash benchmarks/toy_table.sh [OUT_DIR]
set -euo pipefail
cd "$(dirname "$0")/.."
out=${1:-runs/toy_table}
rm -rf "$out"
mkdir -p "$out"
export EFFLOW_NUM_THREADS=${EFFLOW_NUM_THREADS:-1}
for exp in toy_cfm toy_fabo toy_consistency_fm toy_meanflow toy_ddpm; do
  build/apps/efflow train configs/experiments/$exp.yaml --out "$out/$exp"
  build/apps/efflow eval "$out/$exp" --nfe 1,2,5,10,100 > /dev/null
done
for exp in toy_rotated_fabo_plain toy_rotated_fabo_equi; do
  build/apps/efflow train configs/experiments/$exp.yaml --out "$out/$exp"
  build/apps/efflow eval "$out/$exp" --nfe 1,5 > /dev/null
done
python3 benchmarks/toy_table.py "$out" > benchmarks/results/toy.md
cat benchmarks/results/toy.md
