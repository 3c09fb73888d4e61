// Normalisation of actions and low-dim observations, fitted on the training data:
//   y = (x - offset) * scale per feature (last axis).
// The plan says which features share what (reference code): a planar pair (x, y) shares one
// symmetric range [-m, m], m = max(|x|, |y|), so a rotation about the origin stays inside the
// range and normalisation commutes with it; min-max features map [min, max] to [-1, 1]; all
// others are left unchanged. The scale and offset are buffers, saved in checkpoints.
#pragma once

#include <utility>
#include <vector>

#include "efflow/nn/module.h"
#include "efflow/policy/geometry.h"

namespace efflow {

struct EFFLOW_EXPORT NormalizationPlan {
  std::vector<std::pair<int64_t, int64_t>> symmetric_pairs;
  std::vector<int64_t> min_max;
  // Pairs of the layout share a symmetric range, scalars are min-max.
  static NormalizationPlan from_layout(const PlanarLayout& layout);
  // The robot action of the paper: (x, y) symmetric, z min-max, 6D rotation and gripper as is.
  static NormalizationPlan pose10();
};

class EFFLOW_EXPORT Normalizer : public nn::Module {
 public:
  explicit Normalizer(int64_t dim);  // identity until fit()
  std::string type_name() const override { return "Normalizer"; }
  // data [..., dim] (any leading shape). A feature whose range is below 1e-4 keeps scale 1.
  void fit(const Tensor& data, const NormalizationPlan& plan);
  Tensor normalize(const Tensor& x) const;    // [..., dim]
  Tensor unnormalize(const Tensor& y) const;  // [..., dim]
  int64_t dim() const { return scale_.numel(); }
  const Tensor& scale() const { return scale_; }
  const Tensor& offset() const { return offset_; }

 private:
  Tensor scale_;
  Tensor offset_;
};

}  // namespace efflow
