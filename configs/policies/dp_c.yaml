# DP-C: Diffusion Policy (plain ConditionalUnet1D) with DDPM, the full ancestral chain (NFE 100).
defaults: [../networks/plain_state]
policy:
  objective: {type: ddpm}
  sampler: {type: ddpm}
