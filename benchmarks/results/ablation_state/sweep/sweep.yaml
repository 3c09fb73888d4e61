# The paper's ablation from low-dim state (EfficientFlow, NoAcc, NonEqui, EquiCFM, EquiMF) with
# EquiDiff and DP-C, on lift, stack and push_t D1 at 100 demonstrations, 3 seeds: 63 jobs, at a
# scale at which the whole sweep finishes in about 4 hours on this 2-core machine (two jobs at
# a time, one thread each; stop and resume it at will):
#   efflow sweep configs/sweeps/ablation_state.yaml --jobs 2
#   efflow report runs/sweeps/ablation_state
# 1500 steps is far below the paper's budget: most of the table measures how fast each method
# starts to succeed, not where it ends (benchmarks/results/policy.md: 4000 steps per run).
experiment: ../experiments/bullet_state.yaml
overrides:
  data: {demos: 100}
  train: {steps: 1500, checkpoint_every: 250}
  eval: {every: 500, episodes: 10, workers: 1}
# Seed first (the slowest key): a sweep stopped part way holds whole seeds of every cell.
grid:
  train: {seed: [0, 1, 2]}
  task: [lift_d1, stack_d1, push_t_d1]
  policy: [efficientflow, noacc, nonequi, equicfm, equimf, equidiff, dp_c]
resources: {threads: 1, memory_mb: 4000, time_min: 60}
