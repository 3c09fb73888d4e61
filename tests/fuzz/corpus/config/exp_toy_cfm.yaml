# Plain conditional flow matching (the paper's NoAcc ablation) on the 2-D six-mode mixture.
#   efflow train configs/experiments/toy_cfm.yaml && efflow eval RUN_DIR --nfe 1,2,5,10,100
defaults: [base/default, tasks/toy_mixture, policies/toy_mlp]
name: toy_cfm
policy:
  objective: {type: cfm}
