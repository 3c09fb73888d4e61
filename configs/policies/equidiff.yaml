# EquiDiff: the equivariant network with DDPM (epsilon prediction, 100 steps, squaredcos_cap_v2), the full ancestral chain (NFE 100; ddim for fewer).
defaults: ["../networks/equi_${obs}"]  # equi_state or equi_image (obs=image)
policy:
  objective: {type: ddpm}
  sampler: {type: ddpm}
eval:
  nfe: [100]           # the full DDPM chain (picks checkpoints/best.h5), then DDIM:
  extra_sampler: {type: ddim}
  extra_nfe: [10]
