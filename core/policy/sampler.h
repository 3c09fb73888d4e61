// Sampler: (field, condition, noise x0, nfe) -> actions. Plugins of kind "sampler".
#pragma once

#include <vector>

#include "efflow/policy/velocity_field.h"

namespace efflow {

// Optional record of a sampling trajectory, for metrics such as the mean velocity change along
// the path. The contract every sampler keeps, for nfe field evaluations:
//   times   nfe + 1 entries: the path time in [0, 1] of each recorded state, increasing,
//           0 = prior noise, 1 = data, in one convention for all methods so that metrics from
//           states and times compare like with like. Euler: its t_i, then 1. MeanFlow:
//           1 - t of its own convention (t = 1 noise). DDPM / DDIM: 1 - (k + 1)/K for the state
//           fed at timestep k (so pure noise at k = K - 1 is 0 and equal steps are equally
//           spaced), then 1.
//   states  nfe + 1 entries: every state fed to the field, then the final output (the
//           returned sample), each [B, Tp, Da].
//   outputs nfe entries: the raw field output at each evaluation (velocity, epsilon or
//           average velocity: not comparable across methods; use states and times for that).
struct SampleTrace {
  std::vector<double> times;
  std::vector<Tensor> states;
  std::vector<Tensor> outputs;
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
