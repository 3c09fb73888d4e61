// Exponential moving average of a model's weights with Diffusion Policy's EMAModel schedule:
// before update number k (k = 0, 1, ...), with s = max(0, k - update_after_step - 1),
//   decay = 0                                                     if s <= 0
//   decay = clamp(1 - (1 + s / inv_gamma)^-power, min_value, max_value) otherwise,
// and ema = decay * ema + (1 - decay) * param. So the first two updates copy the weights.
// Parameters that do not require a gradient, and all buffers, are copied.
#pragma once

#include <memory>

#include "efflow/nn/module.h"

namespace efflow::nn {

struct EmaOptions {
  double power = 0.75;
  double max_value = 0.9999;
  double min_value = 0.0;
  double inv_gamma = 1.0;
  int64_t update_after_step = 0;
};

class EFFLOW_EXPORT EmaModel {
 public:
  // `averaged` must have the same architecture as the models passed to update(); it starts as
  // a copy of `source`.
  EmaModel(std::shared_ptr<Module> averaged, const Module& source, const EmaOptions& options = {});

  double decay_at(int64_t optimization_step) const;
  // One EMA update from `model` (call after each optimiser step).
  void update(const Module& model);

  Module& averaged() { return *averaged_; }
  const std::shared_ptr<Module>& averaged_ptr() const { return averaged_; }
  int64_t optimization_step() const { return optimization_step_; }
  void set_optimization_step(int64_t step) { optimization_step_ = step; }  // checkpoint loading
  double last_decay() const { return last_decay_; }

 private:
  std::shared_ptr<Module> averaged_;
  EmaOptions options_;
  int64_t optimization_step_ = 0;
  double last_decay_ = 0.0;
};

}  // namespace efflow::nn
