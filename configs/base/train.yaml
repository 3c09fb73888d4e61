# Training defaults shared by every experiment. An experiment lists this file in its
# `defaults:` and overrides what it needs, e.g.
#   defaults: [base/train, base/eval]
#   train: {steps: 2000}
# or from the command line: efflow train EXPERIMENT train.steps=2000
train:
  steps: 10000          # optimizer steps
  batch_size: 256       # samples per step
  lr: 1.0e-4            # AdamW learning rate (peak, after warm-up)
  seed: 0               # the one seed of the run: data order, noise, initialization
  log_every: 100        # steps between lines in metrics.jsonl (and the progress display)
  checkpoint_every: 1000  # steps between checkpoints; the last step is always saved
