# EfficientFlow for a CPU budget: the paper's method (equivariant network, FABO, Euler) with the
# CPU recipe's two departures (configs/recipes/cpu_flow.yaml: clean-action prediction, time
# embedding scale 1), which close most of its one-step gap at the main job's budget
# (benchmarks/results/one_step.md). Everything else is policy=efficientflow's.
defaults: [efficientflow, ../recipes/cpu_flow]
