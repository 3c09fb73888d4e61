# resolved config of this run; `efflow train` this file to repeat it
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
eval:
  nfe: [1, 3, 5]
  samples: 4000
  seed: 0
  every: 1000
  episodes: 50
  workers: 1
  slow_nfe: 50
  slow_every: 3000
task:
  type: lift
  variant: D1
data:
  path: data/lift_d1.hdf5
  obs_keys: [robot0_eef_pos, robot0_eef_quat, robot0_gripper_qpos, cube_pos, cube_quat]
  demos: 100
policy:
  encoder:
    type: state_equi
    group_order: 8
    hidden_fields: 32
    out_fields: 16
    layers: 2
  velocity_field:
    type: equi_unet1d
    group_order: 8
    action_embed_fields: 16
    down_dims: [16, 32, 64]
    kernel_size: 5
    n_groups: 8
    diffusion_step_embed_dim: 64
  objective:
    type: fabo
    time_embedding_scale: 1.0
  sampler:
    type: euler
  prediction: clean_action
name: bullet_state
