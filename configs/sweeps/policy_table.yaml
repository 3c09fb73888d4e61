# The policy table of benchmarks/results/policy.md: lift, stack and push_t D1 from low-dim
# state, 100 demonstrations, one seed, x efficientflow, nonequi, equidiff, dp_c and noacc, every
# run with one budget (4000 steps of batch 64, lr 1e-3), the same data files, training seed and
# evaluation episodes (20 per evaluation, every 1000 steps, at each NFE of the policy file:
# Euler 1/3/5 for the flows, DDPM 100 and DDIM 10 for the diffusion ones). Two runs side by side,
# one thread each:
#   efflow sweep configs/sweeps/policy_table.yaml --jobs 2     (about 5 hours on 2 cores)
#   efflow report runs/sweeps/policy_table
# The datasets come first (each task file's comment gives the collect command).
experiment: ../experiments/bullet_state.yaml
overrides:
  data: {demos: 100}
  train: {steps: 4000, checkpoint_every: 500}
  eval: {every: 1000, episodes: 20, workers: 1}
grid:
  task: [stack_d1, lift_d1, push_t_d1]
  policy: [efficientflow, nonequi, equidiff, dp_c, noacc]
resources: {threads: 1, memory_mb: 4000, time_min: 90}
