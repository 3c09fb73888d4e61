# FABO with a plain (non-equivariant) UNet on the rotated mixture, 4 training angles: the
# baseline for toy_rotated_fabo_equi.yaml.
defaults: [base/default, tasks/toy_rotated_mixture]
name: toy_rotated_fabo_plain
policy:
  encoder: {type: state_mlp}
  velocity_field: {type: unet1d, down_dims: [32, 64], kernel_size: 3, n_groups: 8,
                   diffusion_step_embed_dim: 32}
  objective: {type: fabo}
train: {steps: 2000, batch_size: 128, lr: 1.0e-3, warmup_steps: 200, log_every: 200}
eval: {nfe: [1, 5], conditions: 4, heldout: 4}
