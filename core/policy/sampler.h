// Sampler: (field, condition, noise x0, nfe) -> actions. Plugins of kind "sampler".
#pragma once

#include <vector>

#include "efflow/policy/velocity_field.h"

namespace efflow {

// Optional record of a sampling trajectory: the state and the network output at each
// evaluation, for metrics such as the mean velocity change along the path.
struct SampleTrace {
  std::vector<double> times;
  std::vector<Tensor> states;   // x_i, [B, Tp, Da]
  std::vector<Tensor> outputs;  // field output at (x_i, t_i)
};

class EFFLOW_EXPORT Sampler {
 public:
  static constexpr const char* kKind = "sampler";
  virtual ~Sampler() = default;
  // x0 [B, Tp, Da] is the prior sample; nfe is the number of field evaluations (a sampler with
  // a fixed count, like DDPM's full chain, says so in its doc and ignores other values only if
  // it documents that; otherwise UserError). rng serves stochastic samplers.
  virtual Tensor sample(const VelocityField& field, const Tensor& condition, const Tensor& x0,
                        int nfe, Rng& rng, SampleTrace* trace = nullptr) const = 0;
};

}  // namespace efflow
