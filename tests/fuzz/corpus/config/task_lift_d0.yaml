# lift, variant D0, from low-dim state: the dataset efflow collect writes with
#   efflow collect --task lift --variant D0 --episodes 112 --out data/lift_d0.hdf5 --workers 2
# (112 episodes: the default 10% validation split leaves 101 in mask/train). data.path is
# relative to the directory efflow runs in.
task: {type: lift, variant: D0}
data:
  path: data/lift_d0.hdf5
  obs_keys: [robot0_eef_pos, robot0_eef_quat, robot0_gripper_qpos, cube_pos, cube_quat]
