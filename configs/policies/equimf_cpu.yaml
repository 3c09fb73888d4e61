# equimf with the part of the CPU recipe of flow policies that MeanFlow can take: the time
# embedding scale 1 (of both t and r). Not the clean-action prediction: MeanFlow's field is the
# average velocity over [t, r], whose endpoint reading (F - x) / (r - t) has no value at r = t,
# where MeanFlow trains its instantaneous velocity, so the objective refuses it. The flow
# methods of the v2 ablation (configs/sweeps/ablation_state_v2.yaml) share the rest.
defaults: [equimf]
policy:
  objective: {time_embedding_scale: 1.0}
