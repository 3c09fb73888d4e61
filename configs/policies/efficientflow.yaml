# EfficientFlow: equivariant network + flow matching with the flow acceleration upper bound (FABO), Euler sampling (1 step by default).
defaults: [../networks/equi_state]
policy:
  objective: {type: fabo}
  sampler: {type: euler}
