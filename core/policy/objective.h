// Objective: (field, clean actions x1, condition, rng) -> named loss terms. The trainer
// differentiates `total`; the other terms are logged. Plugins of kind "objective".
//
// Time convention of the flow objectives (reference code): t = 0 is noise, t = 1 is data,
// x_t = t x1 + (1 - t) x0. MeanFlow uses its own convention internally and says so.
#pragma once

#include <string>
#include <utility>
#include <vector>

#include "efflow/policy/velocity_field.h"

namespace efflow {

// Where training is when loss() runs, for objectives whose loss changes over training (FABO's
// lambda warm-up). `step` counts the optimiser steps taken before this one (0 at the first), so
// it is restored exactly by a resume and is the same for every data-parallel shard of a batch.
// Outside training (tests, diagnostics) it is the default: step 0 of a run of unknown length.
struct TrainingProgress {
  int64_t step = 0;
  int64_t total_steps = 0;  // train.steps; 0 when unknown
};

struct LossTerms {
  Tensor total;                                       // scalar
  std::vector<std::pair<std::string, Tensor>> terms;  // scalars, for logging
};

class EFFLOW_EXPORT Objective {
 public:
  static constexpr const char* kKind = "objective";
  virtual ~Objective() = default;
  virtual LossTerms loss(const VelocityField& field, const Tensor& x1, const Tensor& condition,
                         Rng& rng, const TrainingProgress& progress) const = 0;
  // The sampler used when the config names none (e.g. "euler" for cfm and fabo).
  virtual std::string default_sampler() const = 0;
  // The objective's time units are multiplied by this before the field's sinusoidal time
  // embedding (PolicyShapes::time_embedding_scale).
  virtual double time_embedding_scale() const { return 99.0; }
  virtual bool uses_second_time() const { return false; }
  // True when the objective trains on the flow path x_t = t x1 + (1 - t) x0 with target velocity
  // x1 - x0 (t = 1 is data) and its sampler integrates that velocity: then the field may predict
  // clean actions instead (policy.prediction: clean_action, core/policy/prediction.h).
  virtual bool supports_clean_action_prediction() const { return false; }
  // Throws UserError (message starting with the parameter's key) when the objective's options
  // cannot hold over a run of `total_steps` steps, e.g. a warm-up longer than the run.
  virtual void check_run_length(int64_t /*total_steps*/) const {}
};

}  // namespace efflow
