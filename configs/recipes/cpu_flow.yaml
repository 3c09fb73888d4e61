# The CPU recipe of flow-matching policies (benchmarks/results/one_step.md), shared by the
# *_cpu policy presets so that every flow method of a comparison departs from its paper in the
# same two ways:
#   - the field predicts clean actions, read as v = (F - x) / max(1 - t, 0.05), so Euler's one
#     step from t = eps is the network's own output (the papers' fields predict velocity);
#   - the objective's time embedding scale is 1 instead of the reference's 99, so FABO's
#     difference of two evaluations dt = 0.01 apart stays local (at 99 the top embedding
#     frequency turns 0.99 rad between them and FABO flattens the field).
# A policy file lists it after its method: defaults: [noacc, ../recipes/cpu_flow].
policy:
  prediction: clean_action
  objective: {time_embedding_scale: 1.0}
