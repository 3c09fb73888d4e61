# NonEqui ablation: FABO and Euler with the plain (non-equivariant) network.
defaults: [../networks/plain_state]
policy:
  objective: {type: fabo}
  sampler: {type: euler}
