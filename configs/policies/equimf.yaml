# EquiMF: the equivariant network trained with MeanFlow's average-velocity objective, MeanFlow's one/few-step sampler.
defaults: ["../networks/equi_${obs}"]  # equi_state or equi_image (obs=image)
policy:
  objective: {type: meanflow}
  sampler: {type: meanflow}
eval:
  nfe: [1, 3, 5]       # rollouts at each (the first picks checkpoints/best.h5)
