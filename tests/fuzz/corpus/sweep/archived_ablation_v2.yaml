# The paper's ablation from low-dim state, v2 (issue 25; benchmarks/results/ablation_v2.md): at a
# budget where methods succeed and with one recipe for every flow method. 63 jobs: the five
# flow methods with the CPU recipe of flow policies (configs/recipes/cpu_flow.yaml: clean-action
# prediction and time embedding scale 1; MeanFlow takes the scale only) and the two diffusion
# baselines with their papers' settings (epsilon prediction, 100 DDPM steps), on lift, stack and
# square D1 at 100 demonstrations, 3 seeds. Every job has the main job's budget: 6000 steps of
# batch 64 in 2 data-parallel shards (the same weights at any thread count), lr 2e-3 held high
# by a cosine spread over 60000 steps; the same optimiser, EMA and evaluation episodes for all.
# Rollouts every 1000 steps, 50 episodes (eval.seed 0, the same episodes for every job), at
# Euler/MeanFlow NFE 1, 3, 5 for the flows and DDIM 10 for the diffusion methods; their
# DDPM-100 chain (~100x a one-step decision) only at steps 3000 and 6000 (eval.slow_nfe). The
# one-step diagnostics on the held-out demos every 1000 steps. Resumable (run it again); two
# jobs side by side, one thread each:
#   efflow collect --task lift --variant D1 --episodes 112 --seed 1 --workers 2 --out data/lift_d1.hdf5
#   efflow collect --task stack --variant D1 --episodes 112 --seed 1 --workers 2 --out data/stack_d1.hdf5
#   efflow collect --task square --variant D1 --episodes 112 --seed 1 --workers 2 --out data/square_d1.hdf5
#   efflow sweep configs/sweeps/ablation_state_v2.yaml --jobs 2
#   efflow report runs/sweeps/ablation_state_v2
# The first sweep (ablation_state.yaml, 1500 steps, the papers' recipe) stays as history.
experiment: ../experiments/bullet_state.yaml
overrides:
  data: {demos: 100}
  train: {steps: 6000, lr: 2.0e-3, schedule_steps: 60000, data_parallel: 2, checkpoint_every: 500,
          diagnose_every: 1000}
  eval: {every: 1000, episodes: 50, workers: 1, slow_nfe: 50, slow_every: 3000}
# Seed first (the slowest key): a sweep stopped part way holds whole seeds of every cell.
grid:
  train: {seed: [0, 1, 2]}
  task: [lift_d1, stack_d1, square_d1]
  policy: [efficientflow_cpu, noacc_cpu, nonequi_cpu, equicfm_cpu, equimf_cpu, equidiff, dp_c]
resources: {threads: 1, memory_mb: 4000, time_min: 120}
