// Linear layer: y = x W^T + b, with PyTorch's parameter names (weight [out, in], bias [out]).
#pragma once

#include "efflow/nn/module.h"

namespace efflow::nn {

class EFFLOW_EXPORT Linear : public UnaryModule {
 public:
  // PyTorch-default initialisation from `rng`.
  Linear(int64_t in_features, int64_t out_features, Rng& rng, bool bias = true);
  std::string type_name() const override { return "Linear"; }
  // x [..., in] -> [..., out]; one GEMM.
  Tensor forward(const Tensor& x) const override;

  const Tensor& weight() const { return weight_; }
  const Tensor& bias() const { return bias_; }  // undefined without bias
  int64_t in_features() const { return weight_.size(1); }
  int64_t out_features() const { return weight_.size(0); }

 private:
  Tensor weight_;
  Tensor bias_;
};

}  // namespace efflow::nn
