#include "efflow/nn/grad_clip.h"

#include <cmath>

#include "efflow/tensor/tensor_impl.h"

namespace efflow::nn {

double grad_norm(const std::vector<Tensor>& parameters) {
  double sum_sq = 0.0;
  for (const Tensor& p : parameters) {
    Tensor g = p.grad();
    if (!g.defined()) continue;
    dispatch_dtype(g.dtype(), [&]<class T>() {
      const T* d = g.data<T>();
      double s = 0.0;
      for (int64_t i = 0; i < g.numel(); ++i) s += static_cast<double>(d[i]) * d[i];
      sum_sq += s;
    });
  }
  return std::sqrt(sum_sq);
}

double clip_grad_norm(const std::vector<Tensor>& parameters, double max_norm) {
  EFFLOW_CHECK(max_norm > 0) << "clip_grad_norm: max_norm must be positive, got " << max_norm;
  const double norm = grad_norm(parameters);
  const double coef = max_norm / (norm + 1e-6);
  if (coef >= 1.0) return norm;  // PyTorch multiplies by 1 here: nothing changes
  for (const Tensor& p : parameters) {
    Tensor g = p.grad();
    if (!g.defined()) continue;
    dispatch_dtype(g.dtype(), [&]<class T>() {
      T* d = g.data<T>();
      const T c = static_cast<T>(coef);
      for (int64_t i = 0; i < g.numel(); ++i) d[i] *= c;
    });
  }
  return norm;
}

}  // namespace efflow::nn
