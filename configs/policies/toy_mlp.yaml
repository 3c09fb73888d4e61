# A small MLP velocity field for the 2-D toy tasks, with the training budget of the toy
# experiments (each trains in well under 3 minutes on 2 cores). The objective is chosen by
# the experiment file.
policy:
  encoder: {type: state_mlp}
  velocity_field: {type: mlp, hidden_dims: [256, 256, 256], time_embed_dim: 64}
train:
  steps: 4000
  batch_size: 256
  lr: 1.0e-3
  warmup_steps: 200
  log_every: 200
