# Everything an experiment inherits by default: `defaults: [base/default]`.
defaults: [base/train, base/eval]
