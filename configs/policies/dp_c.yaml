# DP-C: Diffusion Policy (plain ConditionalUnet1D) with DDPM, the full ancestral chain (NFE 100).
defaults: ["../networks/plain_${obs}"]  # plain_state or plain_image (obs=image)
policy:
  objective: {type: ddpm}
  sampler: {type: ddpm}
eval:
  nfe: [100]           # the full DDPM chain (picks checkpoints/best.h5), then DDIM:
  extra_sampler: {type: ddim}
  extra_nfe: [10]
