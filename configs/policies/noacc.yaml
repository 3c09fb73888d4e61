# NoAcc ablation: EfficientFlow without the acceleration term (plain conditional flow matching), same network and sampler.
defaults: ["../networks/equi_${obs}"]  # equi_state or equi_image (obs=image)
policy:
  objective: {type: cfm}
  sampler: {type: euler}
eval:
  nfe: [1, 3, 5]       # rollouts at each (the first picks checkpoints/best.h5)
