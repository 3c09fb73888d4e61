# resolved config of this run; `efflow train` this file to repeat it
train:
  steps: 1500
  batch_size: 64
  lr: 1.0e-3
  seed: 0
  log_every: 100
  checkpoint_every: 100
  warmup_steps: 200
eval:
  nfe: [1, 3, 5]
  samples: 4000
  seed: 0
  every: 500
  episodes: 20
  workers: 1
task:
  type: stack
  variant: D1
data:
  path: data/stack_d1_images.hdf5
  obs_keys: [robot0_eef_pos, robot0_eef_quat, robot0_gripper_qpos]
  cameras: [agentview, robot0_eye_in_hand]
  image_crop: 76
  demos: 100
policy:
  encoder:
    type: image_cnn
    base_width: 16
    channels_per_group: 8
    feature_dim: 64
    num_keypoints: 32
  velocity_field:
    type: unet1d
    down_dims: [48, 96, 192]
    kernel_size: 5
    n_groups: 8
    diffusion_step_embed_dim: 64
  objective:
    type: fabo
  sampler:
    type: euler
name: bullet_state
