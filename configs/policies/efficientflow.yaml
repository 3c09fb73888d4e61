# EfficientFlow: equivariant network + flow matching with the flow acceleration upper bound (FABO), Euler sampling (1 step by default).
defaults: ["../networks/equi_${obs}"]  # equi_state or equi_image (obs=image)
policy:
  objective: {type: fabo}
  sampler: {type: euler}
eval:
  nfe: [1, 3, 5]       # rollouts at each (the first picks checkpoints/best.h5)
