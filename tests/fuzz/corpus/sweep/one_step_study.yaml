# The one-step study of benchmarks/results/one_step.md (issue 28): which recipe closes
# EfficientFlow's NFE-1 gap at the main job's budget (6000 steps of batch 64 in 2 data-parallel
# shards, lr 2e-3 held high by a cosine spread over 60000 steps) on the main job's data (all 101
# demonstrations of mask/train, as the archived runs of the paper's recipe), every arm
# with the same data files, training seeds and 50 evaluation episodes (eval.seed 0) at NFE 1, 3
# and 5 of the final EMA weights. The arms are listed one by one (include), most informative
# first, so that a sweep stopped part way holds the answers that matter most. One-step
# diagnostics on the held-out demos every 1000 steps (train.diagnose_every). Two jobs side by
# side, one thread each (a job: 20-26 minutes that way, 40 s of it the evaluation):
#   efflow collect --task stack --variant D1 --episodes 112 --seed 1 --workers 2 --out data/stack_d1.hdf5
#   efflow collect --task lift --variant D1 --episodes 112 --seed 1 --workers 2 --out data/lift_d1.hdf5
#   efflow collect --task stack --variant D1 --episodes 112 --seed 1 --workers 2 --task-option expert_modes=single --out data/stack_d1_single.hdf5
#   efflow sweep configs/sweeps/one_step_study.yaml --jobs 2
#   efflow report runs/sweeps/one_step_study
# The paper's recipe on stack D1 over 3 seeds is the main job's archived runs
# (benchmarks/results/time_to_policy_runs/s12_main_job_seed{0,1,2}), trained with this budget.
experiment: ../experiments/bullet_state.yaml
overrides:
  train: {steps: 6000, lr: 2.0e-3, schedule_steps: 60000, data_parallel: 2, checkpoint_every: 500,
          diagnose_every: 1000}
  eval: {every: 0, episodes: 50, workers: 1, nfe: [1, 3, 5]}
include:
  # The best combination (the preset): clean actions + time scale 1, 3 seeds on stack D1.
  - {task: stack_d1, policy: efficientflow_cpu, train: {seed: 0}}
  - {task: stack_d1, policy: efficientflow_cpu, train: {seed: 1}}
  - {task: stack_d1, policy: efficientflow_cpu, train: {seed: 2}}
  # The paper's recipe (the experiment's default policy), for its diagnostics and NFE 5; it
  # repeats the archived seed 0 of the main job.
  - {train: {seed: 0}}
  # Lift D1: the paper's recipe against the preset.
  - {task: lift_d1, policy: efficientflow, train: {seed: 0}}
  - {task: lift_d1, policy: efficientflow_cpu, train: {seed: 0}}
  # Mode averaging against accuracy: the preset on demonstrations whose expert takes one grasp.
  # (The experiment's task is stack_d1; expert_modes only records what the data file holds.)
  - {task: {expert_modes: single}, policy: efficientflow_cpu,
     data: {path: data/stack_d1_single.hdf5}, train: {seed: 0}}
  # One change at a time from the paper's recipe (the experiment's default policy and task).
  - {policy: {objective: {time_embedding_scale: 1.0}}, train: {seed: 0}}
  - {policy: {prediction: clean_action}, train: {seed: 0}}
  - {policy: {objective: {lambda_warmup_steps: 1000, lambda_ramp_steps: 1000}}, train: {seed: 0}}
  - {policy: {objective: {time_embedding_scale: 10.0}}, train: {seed: 0}}
  # The preset's two changes with more training times near eps.
  - {policy: {prediction: clean_action,
              objective: {time_embedding_scale: 1.0, t_schedule: near_eps_mixture}},
     train: {seed: 0}}
  # Added after the screens: time scale 1 alone (seed 0: 0.52 / 0.96 / 0.94) came close to the
  # preset's 3 seeds, so it gets seeds 1 and 2 too.
  - {policy: {objective: {time_embedding_scale: 1.0}}, train: {seed: 1}}
  - {policy: {objective: {time_embedding_scale: 1.0}}, train: {seed: 2}}
  # Added in the session of 2026-12-21 (second): the lift pair's other seeds (the CPU recipe's
  # lift seeds 0-2 are the v2 ablation's efficientflow_cpu jobs), and twice the width of the
  # paper's network ([16, 32, 64] -> [32, 64, 128]), one change from the paper's recipe.
  - {task: lift_d1, policy: efficientflow, train: {seed: 1}}
  - {task: lift_d1, policy: efficientflow, train: {seed: 2}}
  - {policy: {velocity_field: {down_dims: [32, 64, 128]}}, train: {seed: 0}}
resources: {threads: 1, memory_mb: 4000, time_min: 90}
