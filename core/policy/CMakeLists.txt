target_sources(efflow_core PRIVATE
  geometry.cc normalizer.cc observation.cc policy.cc candidate_selection.cc
  encoder.cc flow_path.cc noise_schedule.cc prediction.cc
  metrics.cc pose.cc)
