#include "efflow/policy/flow_path.h"

#include <numeric>

#include "efflow/tensor/autograd.h"
#include "efflow/tensor/ops.h"

namespace efflow {

Tensor sample_flow_time(int64_t batch, double eps, Rng& rng, DType dtype) {
  return Tensor::uniform({batch}, 0.0, 1.0, rng, dtype) * (1.0 - eps) + eps;
}

Tensor per_sample(const Tensor& t, int64_t rank) {
  Shape shape(rank, 1);
  shape[0] = t.numel();
  return reshape(t, shape);
}

Tensor flow_interpolate(const Tensor& x0, const Tensor& x1, const Tensor& t) {
  const Tensor tb = per_sample(t, x1.dim());
  return x0 + tb * (x1 - x0);
}

Tensor per_sample_mean(const Tensor& x) {
  std::vector<int64_t> axes(x.dim() - 1);
  std::iota(axes.begin(), axes.end(), 1);
  return mean(x, axes);
}

Tensor mean_flow_time_derivative(const VelocityField& field, const Tensor& z, const Tensor& r,
                                 const Tensor& t, const Tensor& condition, const Tensor& v,
                                 double step) {
  EFFLOW_CHECK(step > 0) << "mean_flow_time_derivative: step must be > 0, got " << step;
  NoGradGuard no_grad;
  auto at = [&](double s) { return field.forward(z + v * s, t + s, condition, r); };
  const Tensor d1 = at(step) - at(-step);
  const Tensor d2 = at(2 * step) - at(-2 * step);
  return (d1 * 8.0 - d2) * (1.0 / (12.0 * step));
}

}  // namespace efflow
