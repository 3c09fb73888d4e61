#include "efflow/nn/init.h"

#include <cmath>

#include "efflow/tensor/tensor_impl.h"

namespace efflow::nn {

int64_t fan_in(const Shape& weight_shape) {
  EFFLOW_CHECK(weight_shape.size() >= 2)
      << "fan_in needs a weight with >= 2 dims, got " << shape_string(weight_shape);
  int64_t fan = weight_shape[1];
  for (size_t i = 2; i < weight_shape.size(); ++i) fan *= weight_shape[i];
  return fan;
}

void uniform_(Tensor& tensor, double low, double high, Rng& rng) {
  dispatch_dtype(tensor.dtype(), [&]<class T>() {
    T* data = tensor.data<T>();
    for (int64_t i = 0; i < tensor.numel(); ++i)
      data[i] = static_cast<T>(low + (high - low) * rng.uniform());
  });
}

void kaiming_uniform_(Tensor& tensor, double a, Rng& rng) {
  const double gain = std::sqrt(2.0 / (1.0 + a * a));
  const double bound = gain * std::sqrt(3.0 / static_cast<double>(fan_in(tensor.shape())));
  uniform_(tensor, -bound, bound, rng);
}

Tensor default_weight(const Shape& shape, Rng& rng, DType dtype) {
  Tensor weight = Tensor::empty(shape, dtype);
  kaiming_uniform_(weight, std::sqrt(5.0), rng);
  return weight;
}

Tensor default_bias(int64_t n, int64_t fan_in, Rng& rng, DType dtype) {
  Tensor bias = Tensor::zeros({n}, dtype);
  if (fan_in > 0) {
    const double bound = 1.0 / std::sqrt(static_cast<double>(fan_in));
    uniform_(bias, -bound, bound, rng);
  }
  return bias;
}

}  // namespace efflow::nn
