# Consistency flow matching (the EquiCFM ablation), two segments on the 2-D six-mode mixture.
#   efflow train configs/experiments/toy_consistency_fm.yaml && efflow eval RUN_DIR --nfe 1,2,5,10,100
defaults: [base/default, tasks/toy_mixture, policies/toy_mlp]
name: toy_consistency_fm
policy:
  objective: {type: consistency_fm}
