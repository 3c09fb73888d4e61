// AdamW with PyTorch's semantics (torch.optim.AdamW, amsgrad off): per parameter and step,
//   p -= lr * weight_decay * p                       (decoupled weight decay, first)
//   m = beta1 m + (1 - beta1) g;  v = beta2 v + (1 - beta2) g^2
//   p -= lr / (1 - beta1^t) * m / (sqrt(v) / sqrt(1 - beta2^t) + eps)
// with a step count t per parameter; parameters without a gradient are skipped (no decay, no
// step), as in PyTorch. Updates run on the raw data under NoGradGuard.
#pragma once

#include <string>
#include <vector>

#include "efflow/nn/module.h"

namespace efflow::nn {

struct AdamWOptions {
  double lr = 1e-3;
  double beta1 = 0.9;
  double beta2 = 0.999;
  double eps = 1e-8;
  double weight_decay = 1e-2;
};

class EFFLOW_EXPORT AdamW {
 public:
  // Parameters by name (module.named_parameters()); names key the saved state.
  AdamW(NamedTensors parameters, const AdamWOptions& options);
  // Unnamed parameters are named "0", "1", ...
  AdamW(const std::vector<Tensor>& parameters, const AdamWOptions& options);

  void step();
  void zero_grad();

  double lr() const { return options_.lr; }
  void set_lr(double lr) { options_.lr = lr; }  // what a schedule calls before step()
  const AdamWOptions& options() const { return options_; }

  struct ParamState {
    std::string name;
    Tensor param;
    Tensor exp_avg;     // m
    Tensor exp_avg_sq;  // v
    int64_t step = 0;
  };
  const std::vector<ParamState>& state() const { return state_; }
  std::vector<ParamState>& mutable_state() { return state_; }  // for checkpoint loading

 private:
  AdamWOptions options_;
  std::vector<ParamState> state_;
};

}  // namespace efflow::nn
