# The smallest real sweep: cfm and fabo on the toy mixture, 2 seeds (4 jobs, under two minutes
# on 2 cores). The tests and README's first sweep example use it:
#   efflow sweep configs/sweeps/toy_smoke.yaml --jobs 2
#   efflow sweep status runs/sweeps/toy_smoke
experiment: ../experiments/toy_cfm.yaml
overrides: {train: {steps: 1500}}
grid:
  policy: {objective: {type: [cfm, fabo]}}
  train: {seed: [0, 1]}
resources: {threads: 1, memory_mb: 2000, time_min: 10}
