#include "efflow/nn/embedding.h"

#include "efflow/tensor/ops.h"

namespace efflow::nn {

SinusoidalPosEmb::SinusoidalPosEmb(int64_t dim) : dim_(dim) {
  if (dim < 4 || dim % 2 != 0)
    throw UserError("SinusoidalPosEmb: dim must be even and >= 4, got " + std::to_string(dim));
}

Tensor SinusoidalPosEmb::forward(const Tensor& t) const { return sinusoidal_embedding(t, dim_); }

}  // namespace efflow::nn
