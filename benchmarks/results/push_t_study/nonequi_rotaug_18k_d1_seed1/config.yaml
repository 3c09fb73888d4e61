# resolved config of this run, defaults included; `efflow train` this file to repeat it
train:
  steps: 18000
  batch_size: 64
  lr: 2.0e-3
  seed: 1
  log_every: 100
  checkpoint_every: 500
  warmup_steps: 200
  schedule_steps: 60000
  data_parallel: 2
  diagnose_every: 2000
  beta1: 0.95
  beta2: 0.999
  weight_decay: 1e-06
  ema: true
  ema_power: 0.75
  ema_max: 0.9999
  grad_clip_norm: 0.0
  threads: 0
eval:
  nfe: [1, 3]
  samples: 4000
  seed: 0
  every: 6000
  episodes: 50
  workers: 1
  projections: 128
  velocity_nfe: 10
  conditions: 4
  heldout: 4
  equivariance_group: 8
  use_ema: true
  candidates: 5
  reset_every: 10
  max_steps: 0
  extra_nfe: []
  slow_nfe: 0
  slow_every: 0
task:
  type: push_t
  variant: D1
data:
  path: data/push_t_d1.hdf5
  obs_keys: [robot0_pusher_pos, tblock_keypoints, goal_pos, goal_quat, robot0_eef_quat]
  demos: 100
  rotation_augmentation: true
  cameras: []
  image_crop: 0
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
    type: fabo
    time_embedding_scale: 1.0
    eps: 0.01
    t_schedule: uniform
    t_logit_mean: 0.0
    t_logit_std: 1.0
    t_near_eps_fraction: 0.25
    t_near_eps_width: 0.05
    form: reference
    delta_t: 0.01
    lambda_scale: 1.0
    data_weight: 1.0
    lambda_warmup_steps: 0
    lambda_ramp_steps: 0
    detach_r: false
  sampler:
    type: euler
    eps: 0.01
  prediction: clean_action
  prediction_clamp: 0.05
name: bullet_state
