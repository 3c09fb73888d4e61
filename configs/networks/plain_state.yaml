# The plain state policy network of the non-equivariant methods (nonequi, dp_c): Diffusion
# Policy's low-dim convention (the flattened observation history is the global condition) and
# a ConditionalUnet1D whose widths give about the convolution compute of equi_state.yaml's 8
# slices (8 x per-slice [16, 32, 64] squared ~ plain [45, 91, 181] squared).
policy:
  encoder: {type: state_mlp, hidden_dims: []}
  velocity_field: {type: unet1d, down_dims: [48, 96, 192], kernel_size: 5, n_groups: 8,
                   diffusion_step_embed_dim: 64}
