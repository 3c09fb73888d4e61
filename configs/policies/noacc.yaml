# NoAcc ablation: EfficientFlow without the acceleration term (plain conditional flow matching), same network and sampler.
defaults: [../networks/equi_state]
policy:
  objective: {type: cfm}
  sampler: {type: euler}
