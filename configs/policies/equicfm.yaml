# EquiCFM: the equivariant network trained with consistency flow matching (2 segments), Euler sampling.
defaults: ["../networks/equi_${obs}"]  # equi_state or equi_image (obs=image)
policy:
  objective: {type: consistency_fm}
  sampler: {type: euler}
eval:
  nfe: [1, 3, 5]       # rollouts at each (the first picks checkpoints/best.h5)
