# EquiDiff: the equivariant network with DDPM (epsilon prediction, 100 steps, squaredcos_cap_v2), the full ancestral chain (NFE 100; ddim for fewer).
defaults: [../networks/equi_state]
policy:
  objective: {type: ddpm}
  sampler: {type: ddpm}
