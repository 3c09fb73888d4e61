# FABO with the C8-equivariant UNet and encoder on the rotated mixture, 4 training angles: by
# Theorem 1 its sample distribution rotates with the observation, so it generalises to
# held-out angles.
defaults: [base/default, tasks/toy_rotated_mixture]
name: toy_rotated_fabo_equi
policy:
  encoder: {type: state_equi, group_order: 8, hidden_fields: 16, out_fields: 8}
  velocity_field: {type: equi_unet1d, group_order: 8, action_embed_fields: 8,
                   down_dims: [16, 32], kernel_size: 3, n_groups: 8,
                   diffusion_step_embed_dim: 32}
  objective: {type: fabo}
train: {steps: 2000, batch_size: 128, lr: 1.0e-3, warmup_steps: 200, log_every: 200}
eval: {nfe: [1, 5], conditions: 4, heldout: 4}
