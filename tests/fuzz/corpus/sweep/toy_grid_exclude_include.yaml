experiment: ../experiments/toy_cfm.yaml
overrides: {train: {steps: 20}}
grid:
  policy: {objective: {type: [cfm, fabo]}}
  train: {seed: [0, 1, 2]}
exclude: [{policy: {objective: {type: fabo}}, train: {seed: 2}}]
include: [{policy: {objective: {type: meanflow}}, train: {seed: 7}}]
resources: {threads: 1, memory_mb: 4000, time_min: 60, max_parallel: 2}
