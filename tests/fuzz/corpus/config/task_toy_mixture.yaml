# Unconditional 2-D mixture of six separated modes (plugins/tasks/toy_mixture).
task:
  type: toy_mixture
  horizon: 1
  train_size: 20000
