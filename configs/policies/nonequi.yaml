# NonEqui ablation: FABO and Euler with the plain (non-equivariant) network.
defaults: ["../networks/plain_${obs}"]  # plain_state or plain_image (obs=image)
policy:
  objective: {type: fabo}
  sampler: {type: euler}
eval:
  nfe: [1, 3, 5]       # rollouts at each (the first picks checkpoints/best.h5)
