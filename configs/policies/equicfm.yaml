# EquiCFM: the equivariant network trained with consistency flow matching (2 segments), Euler sampling.
defaults: [../networks/equi_state]
policy:
  objective: {type: consistency_fm}
  sampler: {type: euler}
