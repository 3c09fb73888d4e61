#include "efflow/equi/check.h"

#include <cmath>

#include "efflow/equi/image_rotation.h"
#include "efflow/tensor/autograd.h"
#include "efflow/tensor/ops.h"

namespace efflow::equi {

GeometricTensor transform(const GeometricTensor& x, int g) {
  if (x.tensor().dim() == 4 && x.channel_axis() == 1) return rotate_image(x, g);
  return x.transform_channels(g);
}

namespace {

bool is_image(const GeometricTensor& x) { return x.tensor().dim() == 4 && x.channel_axis() == 1; }

Tensor masked(const GeometricTensor& x, double radius) {
  if (radius <= 0 || !is_image(x)) return x.tensor();
  const Tensor& t = x.tensor();
  return t * circular_mask(t.size(2), t.size(3), radius, t.dtype());
}

double frobenius(const Tensor& t) {
  double s = 0;
  for (double v : t.to_vector()) s += v * v;
  return std::sqrt(s);
}

}  // namespace

EquivarianceResult check_equivariance(const TypedFunction& f,
                                      const std::vector<GeometricTensor>& inputs,
                                      const EquivarianceCheckOptions& options) {
  if (inputs.empty()) throw UserError("check_equivariance: no inputs");
  NoGradGuard no_grad;
  const CyclicGroup& group = inputs[0].type().group();
  EquivarianceResult result;
  result.elements = options.elements.empty() ? group.elements() : options.elements;
  const GeometricTensor reference = f(inputs);
  for (int g : result.elements) {
    std::vector<GeometricTensor> moved;
    for (const GeometricTensor& x : inputs) moved.push_back(transform(x, g));
    const GeometricTensor lhs = f(moved);
    const GeometricTensor rhs = transform(reference, g);
    if (lhs.type() != rhs.type() || lhs.shape() != rhs.shape()) {
      throw UserError("check_equivariance: output type or shape changed under " + group.name() +
                      " element " + std::to_string(g));
    }
    const Tensor a = masked(lhs, options.mask_radius).to(DType::kFloat64);
    const Tensor b = masked(rhs, options.mask_radius).to(DType::kFloat64);
    const double denom = frobenius(b);
    const double error = frobenius(a - b) / (denom > 0 ? denom : 1.0);
    result.relative_errors.push_back(error);
    if (error > result.max_relative_error || result.relative_errors.size() == 1) {
      result.max_relative_error = error;
      result.worst_element = g;
    }
  }
  return result;
}

EquivarianceResult check_equivariance(const EquiModule& module, const GeometricTensor& input,
                                      const EquivarianceCheckOptions& options) {
  return check_equivariance(
      [&module](const std::vector<GeometricTensor>& x) { return module.forward(x[0]); }, {input},
      options);
}

EquivarianceResult check_equivariance(const std::function<Tensor(const Tensor&)>& f,
                                      const FieldType& in_type, const FieldType& out_type,
                                      const Tensor& input, int64_t in_channel_axis,
                                      int64_t out_channel_axis,
                                      const EquivarianceCheckOptions& options) {
  return check_equivariance(
      [&](const std::vector<GeometricTensor>& x) {
        return GeometricTensor(f(x[0].tensor()), out_type, out_channel_axis);
      },
      {GeometricTensor(input, in_type, in_channel_axis)}, options);
}

Tensor smooth_test_images(int64_t batch, int64_t channels, int64_t size, double mask_radius,
                          Rng& rng) {
  std::vector<double> values(static_cast<size_t>(batch * channels * size * size), 0.0);
  const double centre = 0.5 * static_cast<double>(size - 1);
  for (int64_t p = 0; p < batch * channels; ++p) {
    for (int blob = 0; blob < 6; ++blob) {
      const double bx = centre + (rng.uniform() - 0.5) * mask_radius;
      const double by = centre + (rng.uniform() - 0.5) * mask_radius;
      const double sigma = 0.12 * size + 0.1 * size * rng.uniform();
      const double amplitude = rng.normal();
      for (int64_t i = 0; i < size; ++i) {
        for (int64_t j = 0; j < size; ++j) {
          const double dx = j - bx, dy = i - by;
          values[(p * size + i) * size + j] +=
              amplitude * std::exp(-0.5 * (dx * dx + dy * dy) / (sigma * sigma));
        }
      }
    }
  }
  Tensor images =
      Tensor::from_vector({batch, channels, size, size}, std::span<const double>(values))
          .to(DType::kFloat32);
  if (mask_radius > 0) {
    // A smooth taper to zero at the disk's edge: a hard cut would put an edge (not smooth,
    // badly interpolated) into every image.
    const double taper = 0.25 * mask_radius;
    std::vector<double> window(static_cast<size_t>(size * size));
    for (int64_t i = 0; i < size; ++i) {
      for (int64_t j = 0; j < size; ++j) {
        const double r = std::hypot(j - centre, i - centre);
        const double u = (r - (mask_radius - taper)) / taper;
        window[i * size + j] =
            u <= 0 ? 1.0 : (u >= 1 ? 0.0 : 0.5 * (1.0 + std::cos(3.141592653589793 * u)));
      }
    }
    images = images *
             Tensor::from_vector({size, size}, std::span<const double>(window)).to(DType::kFloat32);
  }
  return images;
}

}  // namespace efflow::equi
