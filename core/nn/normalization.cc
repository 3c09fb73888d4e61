#include "efflow/nn/normalization.h"

#include "efflow/tensor/ops.h"

namespace efflow::nn {

GroupNorm::GroupNorm(int64_t num_groups, int64_t num_channels, double eps, bool affine,
                     SequenceLayout layout)
    : num_groups_(num_groups), eps_(eps), layout_(layout) {
  if (num_groups <= 0 || num_channels % num_groups != 0)
    throw UserError("GroupNorm: " + std::to_string(num_channels) +
                    " channels cannot be split into " + std::to_string(num_groups) + " groups");
  if (affine) {
    weight_ = register_parameter("weight", Tensor::ones({num_channels}));
    bias_ = register_parameter("bias", Tensor::zeros({num_channels}));
  }
}

Tensor GroupNorm::forward(const Tensor& x) const {
  return group_norm(x, num_groups_, weight_, bias_, eps_, layout_);
}

LayerNorm::LayerNorm(Shape normalized_shape, double eps, bool affine)
    : normalized_shape_(std::move(normalized_shape)), eps_(eps) {
  EFFLOW_CHECK(!normalized_shape_.empty()) << "LayerNorm needs a normalized shape";
  if (affine) {
    weight_ = register_parameter("weight", Tensor::ones(normalized_shape_));
    bias_ = register_parameter("bias", Tensor::zeros(normalized_shape_));
  }
}

Tensor LayerNorm::forward(const Tensor& x) const {
  return layer_norm(x, static_cast<int64_t>(normalized_shape_.size()), weight_, bias_, eps_);
}

}  // namespace efflow::nn
