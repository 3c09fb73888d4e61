// Losses. mse_loss is fused: one pass forward, one pass backward (grads to both inputs).
#include <cmath>

#include "efflow/tensor/elementwise.h"
#include "efflow/tensor/ops.h"

namespace efflow {

Tensor mse_loss(const Tensor& prediction, const Tensor& target) {
  check_same_dtype(prediction, target, "mse_loss");
  if (prediction.shape() != target.shape()) {
    // Broadcasting inputs (rare): the composed ops handle shapes and gradients.
    return mean(square(sub(prediction, target)));
  }
  const int64_t n = prediction.numel();
  EFFLOW_CHECK(n > 0) << "mse_loss: empty input " << shape_string(prediction.shape());
  double total = 0;
  dispatch_dtype(prediction.dtype(), [&]<class T>() {
    const T* p = prediction.data<T>();
    const T* t = target.data<T>();
    // Double accumulation: one pass, accurate for large float tensors.
    for (int64_t i = 0; i < n; ++i) {
      const double d = static_cast<double>(p[i]) - static_cast<double>(t[i]);
      total += d * d;
    }
  });
  Tensor out = Tensor::scalar(total / static_cast<double>(n), prediction.dtype());
  if (needs_grad(prediction, target)) {
    record(
        out, {prediction, target},
        [prediction, target, n](const Tensor& g) {
          // d/dp = 2 (p - t) g / n, d/dt = -d/dp.
          Tensor gp = Tensor::empty(prediction.shape(), prediction.dtype());
          dispatch_dtype(g.dtype(), [&]<class T>() {
            const T scale = static_cast<T>(2.0 * g.item() / static_cast<double>(n));
            const T* p = prediction.data<T>();
            const T* t = target.data<T>();
            T* d = gp.data<T>();
            parallel_for(n, kElementwiseGrain, [&](int64_t begin, int64_t end) {
              for (int64_t i = begin; i < end; ++i) d[i] = scale * (p[i] - t[i]);
            });
          });
          Tensor gt = target.requires_grad() ? neg(gp) : Tensor();
          return Grads{prediction.requires_grad() ? gp : Tensor(), gt};
        },
        "mse_loss");
  }
  return out;
}

}  // namespace efflow
