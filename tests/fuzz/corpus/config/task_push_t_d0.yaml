# push_t, variant D0, from low-dim state: the dataset efflow collect writes with
#   efflow collect --task push_t --variant D0 --episodes 112 --out data/push_t_d0.hdf5 --workers 2
# (112 episodes: the default 10% validation split leaves 101 in mask/train). data.path is
# relative to the directory efflow runs in.
task: {type: push_t, variant: D0}
data:
  path: data/push_t_d0.hdf5
  obs_keys: [robot0_pusher_pos, tblock_keypoints, goal_pos, goal_quat]
