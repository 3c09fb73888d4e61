# The plain state policy network of the non-equivariant methods (nonequi, dp_c): Diffusion
# Policy's low-dim convention (the flattened observation history is the global condition) and
# a ConditionalUnet1D whose widths give about the compute of equi_state.yaml's 8 slices
# (per-slice [32, 64, 128] x 8 ~ plain [90, 181, 362]).
policy:
  encoder: {type: state_mlp, hidden_dims: []}
  velocity_field: {type: unet1d, down_dims: [96, 192, 384], kernel_size: 5, n_groups: 8,
                   diffusion_step_embed_dim: 64}
