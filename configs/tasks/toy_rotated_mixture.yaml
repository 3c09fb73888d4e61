# 2-D mixture sequences rotated by an observed angle; few training angles
# (plugins/tasks/toy_rotated_mixture).
task:
  type: toy_rotated_mixture
  horizon: 4
  train_angles: 4
  samples_per_angle: 2000
