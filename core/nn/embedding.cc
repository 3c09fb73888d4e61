#include "efflow/nn/embedding.h"

#include "efflow/nn/activation.h"
#include "efflow/nn/linear.h"
#include "efflow/tensor/ops.h"

namespace efflow::nn {

SinusoidalPosEmb::SinusoidalPosEmb(int64_t dim) : dim_(dim) {
  if (dim < 4 || dim % 2 != 0)
    throw UserError("SinusoidalPosEmb: dim must be even and >= 4, got " + std::to_string(dim));
}

Tensor SinusoidalPosEmb::forward(const Tensor& t) const { return sinusoidal_embedding(t, dim_); }

std::shared_ptr<Sequential> time_embedding_mlp(int64_t dim, Rng& rng) {
  auto mlp = std::make_shared<Sequential>();
  mlp->push_back(std::make_shared<SinusoidalPosEmb>(dim));
  mlp->push_back(std::make_shared<Linear>(dim, 4 * dim, rng));
  mlp->push_back(std::make_shared<Mish>());
  mlp->push_back(std::make_shared<Linear>(4 * dim, dim, rng));
  return mlp;
}

}  // namespace efflow::nn
