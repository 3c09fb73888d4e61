target_sources(efflow_core PRIVATE experiment.cc progress.cc trainer.cc evaluate.cc data_source.cc rollout.cc collect.cc sweep.cc)
target_link_libraries(efflow_core PRIVATE nlohmann_json::nlohmann_json)
