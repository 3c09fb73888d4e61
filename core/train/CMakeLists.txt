# core/train (train layer): experiments, the trainer, evaluation and rollouts, collection.
target_sources(efflow_train PRIVATE experiment.cc progress.cc trainer.cc evaluate.cc data_source.cc
               rollout.cc collect.cc data_parallel.cc diagnostics.cc symmetry_check.cc)
target_link_libraries(efflow_train PRIVATE nlohmann_json::nlohmann_json)
