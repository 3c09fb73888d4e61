# Training defaults shared by every experiment. An experiment lists this file in its
# `defaults:` and overrides what it needs, e.g.
#   defaults: [base/train, base/eval]
#   train: {steps: 3000}
# or from the command line: efflow train EXPERIMENT train.steps=3000
# `efflow config FILE` prints the result; the train section's other keys (AdamW betas, EMA,
# warm-up, ...) and their defaults are in core/train/trainer.cc (train_schema).
train:
  steps: 2000             # optimizer steps
  batch_size: 80          # samples per step
  lr: 1.0e-4              # peak AdamW learning rate (after warm-up, then cosine)
  # schedule_steps: 0     # steps the cosine spans; 0 = train.steps (it ends at lr 0). Longer
                          # than train.steps: the run is the start of that longer run, step
                          # for step, and ends with the learning rate still high
  seed: 0                 # the one seed of the run: weights, data order, noise
  log_every: 100          # steps between lines in metrics.jsonl and progress updates
  checkpoint_every: 0     # steps between checkpoints; 0 = only at the end
