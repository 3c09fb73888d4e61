#include "efflow/nn/linear.h"

#include "efflow/nn/init.h"
#include "efflow/tensor/ops.h"

namespace efflow::nn {

Linear::Linear(int64_t in_features, int64_t out_features, Rng& rng, bool bias) {
  EFFLOW_CHECK(in_features > 0 && out_features > 0)
      << "Linear(" << in_features << ", " << out_features << "): sizes must be positive";
  weight_ = register_parameter("weight", default_weight({out_features, in_features}, rng));
  if (bias) bias_ = register_parameter("bias", default_bias(out_features, in_features, rng));
}

Tensor Linear::forward(const Tensor& x) const { return linear(x, weight_, bias_); }

}  // namespace efflow::nn
