# Image policies on stack D1 (issue 12): the paper's method with its visual encoder against the
# plain FABO policy with Diffusion Policy's encoder and against EquiDiff, one seed, the same
# 1500 steps of batch 64 for every method (so the CPU time differs: measured one-thread speeds
# on this machine are 0.87 steps/s for nonequi and 0.20 for efficientflow, about 2 hours for
# efficientflow's 1500 steps with its evaluations). The dataset holds the cameras:
#   efflow collect --task stack --variant D1 --episodes 112 --seed 1 --workers 2 --images --out data/stack_d1_images.hdf5
#   efflow sweep configs/sweeps/policy_images.yaml --jobs 1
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
