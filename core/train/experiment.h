// core/train: turning a resolved experiment config into a trained policy and measured results.
// Depends on everything below it (policy, registry, config, data, sim, nn).
//
// An experiment is a data source + a policy + an evaluator (DESIGN.md). Its config has these
// top-level sections (validated; unknown keys are errors):
//   name:    run name (runs/<name>/<timestamp>)
//   task:    {type: <toy_task or task plugin>, ...its parameters}; a simulated task also takes
//            `variant` (D0, D1, ...), which efflow reads, not the plugin
//   data:    demonstrations for a simulated task (data_schema(): path, demos, obs_keys,
//            cameras and image crop, horizons); a toy task makes its own training set and has
//            no data section
//   policy:  {encoder: {type..}, velocity_field: {type..}, objective: {type..}, sampler: {type..}}
//            (sampler optional: the objective's default)
//   train:   steps, batch size, optimiser, schedule, EMA, logging, checkpoints (train_schema())
//   eval:    what is measured during training and by `efflow eval` (eval_schema())
#pragma once

#include <memory>
#include <string>

#include "efflow/config/config.h"
#include "efflow/policy/policy.h"
#include "efflow/registry/registry.h"
#include "efflow/sim/task.h"
#include "efflow/sim/toy_task.h"
#include "efflow/train/data_source.h"

namespace efflow {

// Built from a config: the data is read once, the policy built once (normalisers not yet
// fitted). A toy experiment keeps its ToyTask (ground truth for the evaluation); a simulated
// one knows how to make fresh task instances for rollouts.
struct Experiment {
  std::unique_ptr<DataSource> data;
  std::unique_ptr<Policy> policy;
  std::string objective_name;
  std::string sampler_name;  // the policy's sampler (configured, or the objective's default)
  std::string task_name;
  std::shared_ptr<ToyTask> toy_task;  // null for a simulated task
  std::string variant;                // simulated tasks
  int64_t action_steps = 8;           // simulated tasks: Ta, steps executed per decision
  // No task: block: demonstrations of a task efflow does not simulate, declared by
  // data.symmetry; evaluated offline (validation loss, the one-step diagnostics' action errors
  // on mask/valid), exported to a bundle for the user's own loop. task_name is "data-only".
  bool data_only = false;
  bool is_toy() const { return toy_task != nullptr; }
};

// What validate_experiment checks beyond the config text and the plugins.
struct ValidationOptions {
  // A simulated task's demonstrations file (data.path) must exist, as every job that trains on
  // it needs it; checked last, so that everything else has been checked when it is refused.
  // false only where configs are checked without their data (the shipped-configs test: CI has
  // no data/ folder).
  bool require_data = true;
  // With the dataset there: the data source and the policy built on its shapes, as train
  // builds them, so that what only the data decides (an observation an equivariant encoder
  // cannot type, images the crop does not fit) is refused too. Off where the experiment is
  // built right after validation anyway (train, eval): the same errors come from there.
  bool build_on_data = true;
};

// Validates the whole config against the experiment schema and the registry (UserError naming
// file, line and key), so that nothing is created for a bad config.
EFFLOW_EXPORT void validate_experiment(const Config& config, const Registry& registry,
                                       const ValidationOptions& options = {});
// The config as the run uses it: every field of the experiment's sections and every parameter of
// its plugin blocks (task included) written out, defaults too (ConfigSchema::fill_defaults), so
// that a run directory's config.yaml says what was trained even after a default changes. A toy
// experiment gets no data section, and an absent sampler block stays absent (the objective's
// default). Resolving a resolved config changes nothing. The config must have passed
// validate_experiment().
EFFLOW_EXPORT Config resolved_experiment_config(const Config& config, const Registry& registry);
// Builds data source and policy. Same config and seed, same initial weights and data.
EFFLOW_EXPORT Experiment build_experiment(const Config& config, const Registry& registry,
                                          uint64_t seed);
// The demonstrations of the data file's mask/valid, cut into windows as the training data is
// (the same keys, conversions and horizons): the held-out windows the one-step diagnostics
// (diagnostics.h) measure on. Simulated tasks only. UserError naming the file when it has none.
EFFLOW_EXPORT std::unique_ptr<DataSource> build_held_out_data(const Config& config,
                                                              const Registry& registry);
// Fits the policy's normalisers on the data's training split (actions and low-dim
// observations), as training does before its first step.
EFFLOW_EXPORT void fit_normalizers(Experiment& experiment);
// The same on rows already gathered by experiment.data->normalizer_rows() (the trainer reads
// them once for this and for symmetry_warnings()).
EFFLOW_EXPORT void fit_normalizers(Experiment& experiment, const TrainingRows& rows);
// Another policy of the same structure for `shapes` (e.g. the EMA copy): no data is read.
EFFLOW_EXPORT std::unique_ptr<Policy> build_policy(const Config& config, const Registry& registry,
                                                   const PolicyShapes& shapes, uint64_t seed);
// A fresh instance of the experiment's simulated task (one per rollout worker).
EFFLOW_EXPORT std::shared_ptr<Task> make_sim_task(const Config& config, const Registry& registry);
// The task block's variant, checked against the task's variants (UserError naming the key).
EFFLOW_EXPORT std::string sim_variant(const Config& config, const Task& task);
// True when the config's task names a toy_task plugin.
EFFLOW_EXPORT bool is_toy_experiment(const Config& config, const Registry& registry);
// No task: block: demonstrations of a task efflow does not simulate (Experiment::data_only).
EFFLOW_EXPORT bool is_data_only_experiment(const Config& config);

}  // namespace efflow
