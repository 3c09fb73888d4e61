# The like-for-like baseline of toy_rotated_fabo_equi.yaml: the same encoder, UNet and widths
# over the trivial group C1 (an ordinary MLP encoder and UNet: nothing ties the rotated
# observations together). Same parameters per group slice; C8 runs 8 slices (8x the compute).
defaults: [./toy_rotated_fabo_equi]
name: toy_rotated_fabo_equi_c1
policy:
  encoder: {group_order: 1}
  velocity_field: {group_order: 1}
