// SinusoidalPosEmb: Diffusion Policy's timestep embedding, t [B] -> [B, dim] with
// (sin(t f_i), cos(t f_i)), f_i = exp(-log(10000) i / (dim/2 - 1)). No parameters.
// time_embedding_mlp: the diffusion_step_encoder built on it.
#pragma once

#include <memory>

#include "efflow/nn/module.h"
#include "efflow/nn/sequential.h"

namespace efflow::nn {

class EFFLOW_EXPORT SinusoidalPosEmb : public UnaryModule {
 public:
  explicit SinusoidalPosEmb(int64_t dim);
  std::string type_name() const override { return "SinusoidalPosEmb"; }
  Tensor forward(const Tensor& t) const override;
  int64_t dim() const { return dim_; }

 private:
  int64_t dim_;
};

// Diffusion Policy's diffusion_step_encoder: SinusoidalPosEmb(dim) -> Linear(dim, 4 dim) ->
// Mish -> Linear(4 dim, dim), children named "0".."3" as in PyTorch's nn.Sequential.
EFFLOW_EXPORT std::shared_ptr<Sequential> time_embedding_mlp(int64_t dim, Rng& rng);

}  // namespace efflow::nn
