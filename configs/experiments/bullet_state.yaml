# Policies from low-dim state on the Bullet tasks: demonstrations -> training -> rollouts.
#   efflow train configs/experiments/bullet_state.yaml task=stack_d1 policy=nonequi
# picks configs/tasks/stack_d1.yaml and configs/policies/nonequi.yaml in place of the defaults
# below (hydra's config groups). The dataset comes first: see the task file's comment.
defaults: [base/default, tasks/stack_d1, obs/state, policies/efficientflow]
name: bullet_state
train:
  steps: 6000
  batch_size: 64
  lr: 1.0e-3
  warmup_steps: 200
  log_every: 100
  checkpoint_every: 500
eval:
  every: 1000          # rollouts of the EMA policy during training (checkpoints/best.h5)
  episodes: 50         # at each NFE of the policy file's eval.nfe
  workers: 2
  seed: 0
