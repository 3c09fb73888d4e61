// The conditional path shared by the flow-matching objectives (reference convention: t = 0 is
// noise, t = 1 is data): x_t = t x1 + (1 - t) x0 with target velocity x1 - x0.
#pragma once

#include "efflow/tensor/tensor.h"

namespace efflow {

// t ~ U(0, 1) * (1 - eps) + eps, shape [batch], as the reference code draws it.
EFFLOW_EXPORT Tensor sample_flow_time(int64_t batch, double eps, Rng& rng,
                                      DType dtype = DType::kFloat32);
// t [B] viewed as [B, 1, ..., 1] to broadcast against x of rank `rank`.
EFFLOW_EXPORT Tensor per_sample(const Tensor& t, int64_t rank);
// t x1 + (1 - t) x0 with t [B] broadcast over the other dimensions.
EFFLOW_EXPORT Tensor flow_interpolate(const Tensor& x0, const Tensor& x1, const Tensor& t);
// Per-sample mean over all but the first dimension: [B, ...] -> [B].
EFFLOW_EXPORT Tensor per_sample_mean(const Tensor& x);

}  // namespace efflow
