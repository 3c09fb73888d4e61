# Camera observations, as the paper's visuomotor policies: the agent view and the eye-in-hand
# view at 84x84, cut to 76x76 patches (random crops when training, the centre when evaluating),
# with the proprioception; the networks are configs/networks/*_image.yaml. The dataset must hold
# the images (its low-dim data are those of the same collection without them):
#   efflow collect --task stack --variant D1 --episodes 112 --seed 1 --images --out data/stack_d1_images.hdf5
#   efflow train configs/experiments/bullet_state.yaml task=stack_d1 obs=image data.path=data/stack_d1_images.hdf5
data:
  obs_keys: [robot0_eef_pos, robot0_eef_quat, robot0_gripper_qpos]
  cameras: [agentview, robot0_eye_in_hand]
  image_crop: 76
