// Normalisation layers: GroupNorm and LayerNorm, PyTorch's definitions and names
// (weight initialised to 1, bias to 0). No running statistics, so train and eval agree.
#pragma once

#include <vector>

#include "efflow/nn/module.h"
#include "efflow/tensor/ops.h"

namespace efflow::nn {

// x [B, C, ...] normalised per sample over each group of C/groups channels (and all positions).
// With SequenceLayout::kBatchInnermost, x is [C, T, B].
class EFFLOW_EXPORT GroupNorm : public UnaryModule {
 public:
  GroupNorm(int64_t num_groups, int64_t num_channels, double eps = 1e-5, bool affine = true,
            SequenceLayout layout = SequenceLayout::kBatchFirst);
  std::string type_name() const override { return "GroupNorm"; }
  Tensor forward(const Tensor& x) const override;

  int64_t num_groups() const { return num_groups_; }
  const Tensor& weight() const { return weight_; }
  const Tensor& bias() const { return bias_; }

 private:
  int64_t num_groups_;
  double eps_;
  SequenceLayout layout_;
  Tensor weight_;
  Tensor bias_;
};

// Normalises over the trailing dimensions `normalized_shape`.
class EFFLOW_EXPORT LayerNorm : public UnaryModule {
 public:
  explicit LayerNorm(Shape normalized_shape, double eps = 1e-5, bool affine = true);
  std::string type_name() const override { return "LayerNorm"; }
  Tensor forward(const Tensor& x) const override;

 private:
  Shape normalized_shape_;
  double eps_;
  Tensor weight_;
  Tensor bias_;
};

}  // namespace efflow::nn
