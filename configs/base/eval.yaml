# Evaluation defaults: what `efflow eval RUN_DIR` measures unless told otherwise
# (`--nfe 1,2,5,10` on the command line wins over eval.nfe).
eval:
  nfe: [1, 2, 5, 10]    # numbers of function evaluations to sample with
  samples: 4000         # samples per NFE for the distribution metrics
  seed: 1               # separate from train.seed so evaluation noise is not training noise
