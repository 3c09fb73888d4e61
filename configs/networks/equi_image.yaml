# The C8-equivariant image policy network of the equivariant methods: the paper's encoder
# (image_equi: an equivariant ResNet on the agent view, a ResNet-18 on the eye-in-hand view, the
# proprioception typed, fused into regular fields) and equi_state's field. Widths chosen for a
# 2-core CPU (stage fields [2, 4, 8, 16]: 2.2 s for a batch-64 training step of the encoder
# against 5.9 s for [4, 8, 16, 32], benchmarks/results/policy_images.md); the paper's encoder gives 256 regular fields from the agent view
# (trunk_out_fields), 256 features from the eye-in-hand view (plain_feature_dim, with a full
# plain_base_width 64) and fuses them into 256 fields (out_fields).
defaults: [equi_state]
policy:
  encoder: {type: image_equi, group_order: 8, rotating_camera: agentview_image,
            plain_cameras: [robot0_eye_in_hand_image], stage_fields: [2, 4, 8, 16],
            blocks_per_stage: 2, trunk_out_fields: 32, plain_base_width: 16,
            plain_feature_dim: 64, out_fields: 16}
