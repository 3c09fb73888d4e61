// core/train: turning a resolved experiment config into a trained policy and measured results.
// Depends on everything below it (policy, registry, config, nn).
//
// An experiment config has these top-level sections (validated; unknown keys are errors):
//   name:    run name (runs/<name>/<timestamp>)
//   task:    {type: <toy_task or task plugin>, ...its parameters}
//   policy:  {encoder: {type..}, velocity_field: {type..}, objective: {type..}, sampler: {type..}}
//            (sampler optional: the objective's default)
//   train:   steps, batch size, optimiser, schedule, EMA, logging, checkpoints (train_schema())
//   eval:    what `efflow eval` measures by default (eval_schema())
#pragma once

#include <memory>
#include <string>

#include "efflow/config/config.h"
#include "efflow/policy/policy.h"
#include "efflow/policy/toy_task.h"
#include "efflow/registry/registry.h"

namespace efflow {

// A policy and its toy task, built from a config. Building twice from the same config and
// seed gives the same initial weights.
struct ToyExperiment {
  std::shared_ptr<ToyTask> task;
  std::unique_ptr<Policy> policy;
  std::string objective_name;
  std::string task_name;
};

// Validates the whole config against the experiment schema and the registry (UserError naming
// file, line and key), so that nothing is created for a bad config.
EFFLOW_EXPORT void validate_experiment(const Config& config, const Registry& registry);
// Builds task and policy (normalisers not yet fitted). UserError if the task is not a toy task.
EFFLOW_EXPORT ToyExperiment build_toy_experiment(const Config& config, const Registry& registry,
                                                 uint64_t seed);
// True when the config's task names a toy_task plugin.
EFFLOW_EXPORT bool is_toy_experiment(const Config& config, const Registry& registry);

}  // namespace efflow
