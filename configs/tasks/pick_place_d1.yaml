# pick_place, variant D1, from low-dim state: the dataset efflow collect writes with
#   efflow collect --task pick_place --variant D1 --episodes 112 --out data/pick_place_d1.hdf5 --workers 2
# (112 episodes: the default 10% validation split leaves 101 in mask/train). data.path is
# relative to the directory efflow runs in.
task: {type: pick_place, variant: D1}
data:
  path: data/pick_place_d1.hdf5
  obs_keys: [robot0_eef_pos, robot0_eef_quat, robot0_gripper_qpos, box_pos, box_quat, can_pos, can_quat, bin_box_pos, bin_box_quat, bin_can_pos, bin_can_quat]
