# MeanFlow average-velocity objective (the EquiMF ablation); one-step sampler on the 2-D six-mode mixture.
#   efflow train configs/experiments/toy_meanflow.yaml && efflow eval RUN_DIR --nfe 1,2,5,10,100
defaults: [base/default, tasks/toy_mixture, policies/toy_mlp]
name: toy_meanflow
policy:
  objective: {type: meanflow}
