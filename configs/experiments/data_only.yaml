# A data-only experiment: demonstrations of a task efflow does not simulate (a robomimic or
# MimicGen dataset of the user's own robot), with no task: block. data.symmetry declares how each
# observation turns with the scene, so the equivariant encoders can type it (position,
# quaternion, planar_points, invariant or not_equivariant); actions are robomimic's 7-D
# (position, axis-angle, gripper). It is evaluated offline on the file's held-out demos
# (mask/valid): the validation loss and the action error of the policy's samples at each NFE
# (the one-step diagnostics), in metrics.jsonl and the progress line. Then
#   efflow export RUN_DIR --out policy.efpb
# and the policy acts in the user's own simulator or robot loop (core/runtime/examples/).
#   efflow train configs/experiments/data_only.yaml data.path=my_robot.hdf5 \
#     'data.obs_keys=[eef_pos, eef_quat, object]' \
#     'data.symmetry={eef_pos: position, eef_quat: quaternion, object: not_equivariant}'
# (an equivariant policy cannot type a not_equivariant key: use policy=nonequi_cpu for those.)
# The default below trains on efflow's own lift demonstrations as if they were foreign.
defaults: [base/default, obs/state, policies/efficientflow_cpu]
name: data_only
data:
  path: data/lift_d1.hdf5
  obs_keys: [robot0_eef_pos, robot0_eef_quat, robot0_gripper_qpos, cube_pos, cube_quat]
  symmetry: {robot0_eef_pos: position, robot0_eef_quat: quaternion, robot0_gripper_qpos: invariant,
             cube_pos: position, cube_quat: quaternion}
train:
  steps: 6000
  batch_size: 64
  lr: 2.0e-3
  warmup_steps: 200
  log_every: 100
  checkpoint_every: 500
  diagnose_every: 1000   # the action errors of the samples on mask/valid at each NFE
eval:
  every: 1000            # the validation loss on mask/valid (no rollouts: no simulator)
