# resolved config of this run, defaults included; `efflow train` this file to repeat it
train:
  steps: 6000
  batch_size: 64
  lr: 2.0e-3
  seed: 1
  log_every: 100
  checkpoint_every: 500
  warmup_steps: 200
  schedule_steps: 60000
  data_parallel: 2
  diagnose_every: 1000
  beta1: 0.95
  beta2: 0.999
  weight_decay: 1e-06
  ema: true
  ema_power: 0.75
  ema_max: 0.9999
  grad_clip_norm: 0.0
  threads: 0
eval:
  nfe: [100]
  samples: 4000
  seed: 0
  extra_sampler:
    type: ddim
    num_train_steps: 100
    beta_schedule: squaredcos_cap_v2
    beta_start: 1e-04
    beta_end: 0.02
    timestep_spacing: trailing
    clip_sample: true
    clip_sample_range: 1.0
  extra_nfe: [10]
  every: 1000
  episodes: 50
  workers: 1
  slow_nfe: 50
  slow_every: 3000
  projections: 128
  velocity_nfe: 10
  conditions: 4
  heldout: 4
  equivariance_group: 8
  use_ema: true
  candidates: 5
  reset_every: 10
  max_steps: 0
task:
  type: square
  variant: D1
  expert_modes: both
data:
  path: data/square_d1.hdf5
  obs_keys: [robot0_eef_pos, robot0_eef_quat, robot0_gripper_qpos, nut_pos, nut_quat, peg_pos, peg_quat]
  demos: 100
  cameras: []
  image_crop: 0
  rotation_augmentation: false
  rotated_cameras: []
  obs_horizon: 2
  horizon: 16
  action_steps: 8
policy:
  encoder:
    type: state_mlp
    hidden_dims: []
    keys: []
    output_dim: 64
  velocity_field:
    type: unet1d
    down_dims: [48, 96, 192]
    kernel_size: 5
    n_groups: 8
    diffusion_step_embed_dim: 64
    cond_predict_scale: true
  objective:
    type: ddpm
    num_train_steps: 100
    beta_schedule: squaredcos_cap_v2
    beta_start: 1e-04
    beta_end: 0.02
  sampler:
    type: ddpm
    num_train_steps: 100
    beta_schedule: squaredcos_cap_v2
    beta_start: 1e-04
    beta_end: 0.02
    clip_sample: true
    clip_sample_range: 1.0
  prediction: velocity
  prediction_clamp: 0.05
name: bullet_state
