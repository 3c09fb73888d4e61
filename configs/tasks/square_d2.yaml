# square, variant D2, from low-dim state: the dataset efflow collect writes with
#   efflow collect --task square --variant D2 --episodes 112 --out data/square_d2.hdf5 --workers 2
# (112 episodes: the default 10% validation split leaves 101 in mask/train). data.path is
# relative to the directory efflow runs in.
task: {type: square, variant: D2}
data:
  path: data/square_d2.hdf5
  obs_keys: [robot0_eef_pos, robot0_eef_quat, robot0_gripper_qpos, nut_pos, nut_quat, peg_pos, peg_quat]
