// PyTorch's default initialisation of layer parameters, drawn from an explicit efflow::Rng.
//
// PyTorch's Linear and Conv layers use kaiming_uniform_(a = sqrt(5)) for the weight, which is
// U(-1/sqrt(fan_in), 1/sqrt(fan_in)), and the same bound for the bias. Values are drawn in
// float64 and rounded, so the same seed gives the same numbers in float32 and float64.
#pragma once

#include <cstdint>

#include "efflow/tensor/tensor.h"
#include "efflow_export.h"

namespace efflow::nn {

// fan_in of a weight as PyTorch computes it: shape[1] * prod(shape[2:]). For a transposed
// convolution's [Cin, Cout/groups, K] weight that is Cout/groups * K, as in PyTorch.
EFFLOW_EXPORT int64_t fan_in(const Shape& weight_shape);

// In place: U(low, high).
EFFLOW_EXPORT void uniform_(Tensor& tensor, double low, double high, Rng& rng);
// In place: kaiming_uniform_ with leaky-ReLU slope `a`, fan_in mode:
// bound = sqrt(2 / (1 + a^2)) * sqrt(3 / fan_in).
EFFLOW_EXPORT void kaiming_uniform_(Tensor& tensor, double a, Rng& rng);

// Makes a weight of `shape` initialised as PyTorch's Linear/Conv default.
EFFLOW_EXPORT Tensor default_weight(const Shape& shape, Rng& rng, DType dtype = DType::kFloat32);
// Makes a bias [n] with U(-1/sqrt(fan_in), 1/sqrt(fan_in)) (zero when fan_in is 0).
EFFLOW_EXPORT Tensor default_bias(int64_t n, int64_t fan_in, Rng& rng,
                                  DType dtype = DType::kFloat32);

}  // namespace efflow::nn
