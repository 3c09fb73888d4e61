# Why no policy succeeds on push_t (issue 25, part 3; benchmarks/results/push_t.md): EfficientFlow
# with the CPU recipe at the v2 ablation's budget, on the fixed-goal variant (D0, the task
# Diffusion Policy's Push-T is) and on the random-goal one (D1, the only variant trained before),
# with the score (each episode's best clip(coverage / 0.95), Diffusion Policy's "mean score")
# beside the success rate. Data:
#   efflow collect --task push_t --variant D0 --episodes 112 --seed 1 --workers 2 --out data/push_t_d0.hdf5
#   efflow collect --task push_t --variant D1 --episodes 112 --seed 1 --workers 2 --out data/push_t_d1.hdf5
experiment: ../experiments/bullet_state.yaml
overrides:
  policy: efficientflow_cpu
  data: {demos: 100}
  train: {steps: 6000, lr: 2.0e-3, schedule_steps: 60000, data_parallel: 2, checkpoint_every: 500,
          diagnose_every: 1000}
  eval: {every: 2000, episodes: 50, workers: 1, nfe: [1, 3, 5]}
grid:
  train: {seed: [0]}
  task: [push_t_d0, push_t_d1]
# One thread per job: it runs beside the other sweeps of a session.
resources: {threads: 1, memory_mb: 4000, time_min: 120}
