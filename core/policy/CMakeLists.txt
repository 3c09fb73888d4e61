# core/policy (policy layer): the four interfaces, Policy, normalisers, candidate selection.
target_sources(efflow_policy PRIVATE
  geometry.cc normalizer.cc observation.cc policy.cc candidate_selection.cc
  encoder.cc flow_path.cc noise_schedule.cc prediction.cc
  metrics.cc pose.cc)
