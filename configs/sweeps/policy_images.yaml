# Image policies on stack D1 (issue 12): the paper's method with its visual encoder against the
# plain FABO policy with Diffusion Policy's encoder and against EquiDiff, one seed, the same
# 1500 steps of batch 64 for every method (so the CPU time differs: one thread each on this
# machine, 0.46 steps/s for efficientflow, 0.50 for equidiff, 1.13 for nonequi; the whole sweep
# 86 minutes on two workers). Results: benchmarks/results/policy_images.md. The dataset holds
# the cameras:
#   efflow collect --task stack --variant D1 --episodes 112 --seed 1 --workers 2 --images --out data/stack_d1_images.hdf5
#   efflow sweep configs/sweeps/policy_images.yaml --jobs 2
#   efflow report runs/sweeps/policy_images
experiment: ../experiments/bullet_state.yaml
overrides:
  obs: image
  task: stack_d1
  data: {demos: 100, path: data/stack_d1_images.hdf5}
  train: {steps: 1500, checkpoint_every: 100}
  eval: {every: 500, episodes: 20, workers: 1}
grid:
  train: {seed: [0]}
  policy: [efficientflow, equidiff, nonequi]
resources: {threads: 1, memory_mb: 8000, time_min: 240}
