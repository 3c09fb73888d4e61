#include "efflow/sim/toy_task.h"

#include <cmath>

#include "efflow/tensor/tensor_impl.h"

namespace efflow {

Tensor rotate_planar(const Tensor& x, const PlanarLayout& layout, double angle_rad) {
  EFFLOW_CHECK(x.size(-1) == layout.dim())
      << "rotate_planar: last axis " << x.size(-1) << " for layout of dimension " << layout.dim();
  Tensor out = x.detach().clone();
  const double c = std::cos(angle_rad), s = std::sin(angle_rad);
  const int64_t d = layout.dim(), rows = x.numel() / d;
  dispatch_dtype(x.dtype(), [&]<class T>() {
    T* p = out.data<T>();
    for (int64_t r = 0; r < rows; ++r) {
      for (auto [i, j] : layout.vectors) {
        const T a = p[r * d + i], b = p[r * d + j];
        p[r * d + i] = static_cast<T>(c * a - s * b);
        p[r * d + j] = static_cast<T>(s * a + c * b);
      }
    }
  });
  return out;
}

Tensor MixtureSequence2D::sample(int64_t rows, Rng& rng, const std::vector<double>& angles) const {
  EFFLOW_CHECK(!components.empty() && horizon >= 1) << "MixtureSequence2D: empty";
  EFFLOW_CHECK(angles.empty() || static_cast<int64_t>(angles.size()) == rows)
      << "MixtureSequence2D: " << angles.size() << " angles for " << rows << " rows";
  double total = 0;
  for (const Component& c : components) total += c.weight;
  std::vector<float> out(rows * horizon * 2);
  for (int64_t r = 0; r < rows; ++r) {
    double u = rng.uniform() * total;
    size_t k = 0;
    while (k + 1 < components.size() && u >= components[k].weight) u -= components[k++].weight;
    const Component& c = components[k];
    const double px = c.mean_x + c.std * rng.normal(), py = c.mean_y + c.std * rng.normal();
    const double angle = angles.empty() ? 0.0 : angles[r];
    const double cs = std::cos(angle), sn = std::sin(angle);
    for (int64_t step = 0; step < horizon; ++step) {
      const double x = px + step * c.step_x + jitter * rng.normal();
      const double y = py + step * c.step_y + jitter * rng.normal();
      out[(r * horizon + step) * 2] = static_cast<float>(cs * x - sn * y);
      out[(r * horizon + step) * 2 + 1] = static_cast<float>(sn * x + cs * y);
    }
  }
  return Tensor::from_vector({rows, horizon, 2}, std::span<const float>(out));
}

}  // namespace efflow
