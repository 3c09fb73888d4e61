# The DDPM baseline (epsilon prediction, 100 steps, squaredcos_cap_v2) on the 2-D six-mode
# mixture, sampled with DDIM so that every NFE from 1 to 100 can be measured.
#   efflow train configs/experiments/toy_ddpm.yaml && efflow eval RUN_DIR --nfe 1,2,5,10,100
defaults: [base/default, tasks/toy_mixture, policies/toy_mlp]
name: toy_ddpm
policy:
  objective: {type: ddpm}
  sampler: {type: ddim}
