// SinusoidalPosEmb: Diffusion Policy's timestep embedding, t [B] -> [B, dim] with
// (sin(t f_i), cos(t f_i)), f_i = exp(-log(10000) i / (dim/2 - 1)). No parameters.
#pragma once

#include "efflow/nn/module.h"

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

}  // namespace efflow::nn
