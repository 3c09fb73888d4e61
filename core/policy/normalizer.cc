#include "efflow/policy/normalizer.h"

#include <algorithm>
#include <cmath>

#include "efflow/tensor/ops.h"

namespace efflow {

NormalizationPlan NormalizationPlan::from_layout(const PlanarLayout& layout) {
  return NormalizationPlan{layout.vectors, layout.scalars};
}

NormalizationPlan NormalizationPlan::pose10() { return NormalizationPlan{{{0, 1}}, {2}}; }

Normalizer::Normalizer(int64_t dim) {
  scale_ = register_buffer("scale", Tensor::ones({dim}));
  offset_ = register_buffer("offset", Tensor::zeros({dim}));
}

void Normalizer::fit(const Tensor& data, const NormalizationPlan& plan) {
  const int64_t d = dim();
  EFFLOW_CHECK(data.size(-1) == d)
      << "Normalizer::fit: data " << shape_string(data.shape()) << " for dimension " << d;
  const int64_t rows = data.numel() / d;
  EFFLOW_CHECK(rows > 0) << "Normalizer::fit: no data";
  const std::vector<double> v = data.to_vector();
  std::vector<double> lo(d, INFINITY), hi(d, -INFINITY), absmax(d, 0.0);
  for (int64_t r = 0; r < rows; ++r) {
    for (int64_t j = 0; j < d; ++j) {
      const double x = v[r * d + j];
      lo[j] = std::min(lo[j], x);
      hi[j] = std::max(hi[j], x);
      absmax[j] = std::max(absmax[j], std::abs(x));
    }
  }
  constexpr double kRangeEps = 1e-4;
  std::vector<float> scale(d, 1.0f), offset(d, 0.0f);
  for (auto [a, b] : plan.symmetric_pairs) {
    const double m = std::max(absmax[a], absmax[b]);
    if (m > kRangeEps) scale[a] = scale[b] = static_cast<float>(1.0 / m);
  }
  for (int64_t j : plan.min_max) {
    const double range = hi[j] - lo[j];
    offset[j] = static_cast<float>(0.5 * (hi[j] + lo[j]));
    // A feature that barely moves in the data (a cube resting on the table: z varies by 1e-5 m
    // of solver noise) keeps scale 1: stretching its noise to [-1, 1] would turn a 0.1 mm
    // difference at run time into a large input (Diffusion Policy's range_eps, 1e-4).
    if (range > kRangeEps) scale[j] = static_cast<float>(2.0 / range);
  }
  scale_.copy_(Tensor::from_vector({d}, std::span<const float>(scale)).to(scale_.dtype()));
  offset_.copy_(Tensor::from_vector({d}, std::span<const float>(offset)).to(offset_.dtype()));
}

Tensor Normalizer::normalize(const Tensor& x) const { return (x - offset_) * scale_; }

Tensor Normalizer::unnormalize(const Tensor& y) const { return y / scale_ + offset_; }

}  // namespace efflow
