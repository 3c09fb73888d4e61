# EfficientFlow's objective: flow matching + the flow acceleration upper bound (FABO) on the 2-D six-mode mixture.
#   efflow train configs/experiments/toy_fabo.yaml && efflow eval RUN_DIR --nfe 1,2,5,10,100
defaults: [base/default, tasks/toy_mixture, policies/toy_mlp]
name: toy_fabo
policy:
  objective: {type: fabo}
