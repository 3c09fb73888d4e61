# The C8-equivariant state policy network of the equivariant methods (efficientflow, noacc,
# equicfm, equimf, equidiff): typed low-dim observations -> regular fields (state_equi), and
# the UNet run on the 8 group slices (equi_unet1d). Per-slice widths chosen for a 2-core CPU
# (benchmarks/results/policy.md: [32, 64, 128] trained too slowly here); the paper's scale is
# down_dims [512, 1024, 2048].
policy:
  encoder: {type: state_equi, group_order: 8, hidden_fields: 32, out_fields: 16, layers: 2}
  velocity_field: {type: equi_unet1d, group_order: 8, action_embed_fields: 16,
                   down_dims: [16, 32, 64], kernel_size: 5, n_groups: 8,
                   diffusion_step_embed_dim: 64}
