# The plain image policy network of the non-equivariant methods: Diffusion Policy's visual
# encoder (image_cnn: a ResNet-18 with GroupNorm and spatial softmax per camera, joined with the
# proprioception) and plain_state's field. base_width 16 for a 2-core CPU (torchvision: 64).
defaults: [plain_state]
policy:
  encoder: {type: image_cnn, base_width: 16, channels_per_group: 8, feature_dim: 64,
            num_keypoints: 32}
