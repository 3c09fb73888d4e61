# EfficientFlow for a CPU budget: the paper's method (equivariant network, FABO, Euler) with two
# departures that close most of its one-step gap at the main job's budget
# (benchmarks/results/one_step.md):
#   - the field predicts clean actions, read as v = (F - x) / max(1 - t, 0.05), so Euler's one
#     step from t = eps is the network's own output (the paper's field predicts velocity);
#   - FABO's time embedding scale 1 instead of the reference's 99, so its difference of the
#     two evaluations dt = 0.01 apart stays local (at 99 the top embedding frequency turns
#     0.99 rad between them and FABO flattens the field).
# Everything else is policy=efficientflow's.
defaults: [efficientflow]
policy:
  prediction: clean_action
  objective: {time_embedding_scale: 1.0}
