// Sinusoidal time embedding (Diffusion Policy's SinusoidalPosEmb), differentiable in t.
#include <cmath>
#include <vector>

#include "efflow/tensor/ops.h"
#include "efflow/tensor/tensor_impl.h"

namespace efflow {

Tensor sinusoidal_embedding(const Tensor& t, int64_t dim) {
  EFFLOW_CHECK(t.dim() == 1) << "sinusoidal_embedding: expects t of shape [B], got "
                             << shape_string(t.shape());
  EFFLOW_CHECK(dim >= 4 && dim % 2 == 0)
      << "sinusoidal_embedding: dim must be even and >= 4, got " << dim;
  const int64_t batch = t.size(0), half = dim / 2;
  // Frequencies as PyTorch computes them: exp(i * -(log(10000) / (half - 1))).
  const double step = std::log(10000.0) / static_cast<double>(half - 1);
  Tensor out = Tensor::empty({batch, dim}, t.dtype());
  // The frequencies in a tensor (from the storage cache: no malloc per call).
  auto frequencies = [half, step]<class T>() {
    Tensor table = Tensor::empty({half}, dtype_of<T>());
    T* f = table.data<T>();
    for (int64_t i = 0; i < half; ++i) f[i] = static_cast<T>(std::exp(-step * i));
    return table;
  };
  dispatch_dtype(t.dtype(), [&]<class T>() {
    const Tensor table = frequencies.template operator()<T>();
    const T* f = table.data<T>();
    const T* tp = t.data<T>();
    T* y = out.data<T>();
    for (int64_t b = 0; b < batch; ++b) {
      for (int64_t i = 0; i < half; ++i) {
        const T arg = tp[b] * f[i];
        y[b * dim + i] = std::sin(arg);
        y[b * dim + half + i] = std::cos(arg);
      }
    }
  });
  if (needs_grad(t)) {
    record(
        out, {t},
        [t, y_saved = out.detach(), dim, half, frequencies](const Tensor& g) {
          Tensor gt = Tensor::empty(t.shape(), t.dtype());
          dispatch_dtype(g.dtype(), [&]<class T>() {
            const Tensor table = frequencies.template operator()<T>();
            const T* f = table.data<T>();
            const T* gp = g.data<T>();
            const T* y = y_saved.data<T>();
            T* d = gt.data<T>();
            for (int64_t b = 0; b < t.size(0); ++b) {
              // d sin(t f)/dt = f cos(t f), d cos(t f)/dt = -f sin(t f)
              T acc = 0;
              for (int64_t i = 0; i < half; ++i) {
                acc += f[i] * (gp[b * dim + i] * y[b * dim + half + i] -
                               gp[b * dim + half + i] * y[b * dim + i]);
              }
              d[b] = acc;
            }
          });
          return Grads{gt};
        },
        "sinusoidal_embedding");
  }
  return out;
}

}  // namespace efflow
