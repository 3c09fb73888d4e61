// Sampler "ddim": deterministic DDIM (eta = 0) with nfe steps, as diffusers' DDIMScheduler
// (set_alpha_to_one, clip_sample, epsilon prediction). Pairs with the ddpm objective.
//
// Timesteps come from ddim_timesteps(): "trailing" (default) starts at k = K - 1, so the first
// evaluation sees pure noise at the step it was trained for; "leading" (diffusers' old default)
// ends at k = 0, which at nfe 1 returns clipped prior noise. Each step moves the state from
// its timestep k to the next listed timestep (alpha_prod_prev = 1 after the last). diffusers
// instead steps to k - K // nfe; that is the same timestep whenever nfe divides K (and always
// for "leading"), but for "trailing" with nfe not dividing K (K = 100, nfe = 3: [99, 66, 32])
// diffusers lands the state at abar[33] and then feeds it to the network as k = 32. Stepping to
// the listed timestep keeps the state and the timestep the network sees consistent.
#include <cmath>

#include "efflow/policy/noise_schedule.h"
#include "efflow/policy/sampler.h"
#include "efflow/registry/plugin_abi.h"
#include "efflow/tensor/ops.h"

namespace efflow {
namespace {

class DdimSampler : public Sampler {
 public:
  explicit DdimSampler(const Params& p)
      : schedule_(NoiseSchedule::from_params(p, "ddim sampler")),
        spacing_(parse_ddim_spacing(p.get_string("timestep_spacing"), "timestep_spacing")),
        clip_(p.get_bool("clip_sample")),
        clip_range_(p.get_double("clip_sample_range")) {}

  Tensor sample(const VelocityField& field, const Tensor& condition, const Tensor& x0, int nfe,
                Rng& rng, SampleTrace* trace) const override {
    const int steps = schedule_.steps();
    if (nfe < 1 || nfe > steps) {
      throw UserError("ddim sampler: nfe must be in [1, " + std::to_string(steps) + "], got " +
                      std::to_string(nfe));
    }
    const std::vector<int> timesteps = ddim_timesteps(steps, nfe, spacing_);
    const int64_t batch = x0.size(0);
    Tensor x = x0;
    for (int i = 0; i < nfe; ++i) {
      const int k = timesteps[i];
      const int k_prev = i + 1 < nfe ? timesteps[i + 1] : -1;
      const Tensor eps = field.forward(x, Tensor::full({batch}, k, x0.dtype()), condition);
      if (trace) {
        // The state fed at timestep k sits at path time 1 - (k + 1)/K (SampleTrace).
        trace->times.push_back(1.0 - static_cast<double>(k + 1) / steps);
        trace->states.push_back(x);
        trace->outputs.push_back(eps);
      }
      const double abar = schedule_.alphas_cumprod[k];
      const double abar_prev = k_prev >= 0 ? schedule_.alphas_cumprod[k_prev] : 1.0;
      Tensor pred_x0 = (x - eps * std::sqrt(1.0 - abar)) * (1.0 / std::sqrt(abar));
      if (clip_) pred_x0 = clamp(pred_x0, -clip_range_, clip_range_);
      // diffusers recomputes epsilon from the clipped x0 only when thresholding; with plain
      // clipping it keeps the network's epsilon.
      x = pred_x0 * std::sqrt(abar_prev) + eps * std::sqrt(1.0 - abar_prev);
    }
    if (trace) {
      trace->times.push_back(1.0);
      trace->states.push_back(x);
    }
    return x;
  }

 private:
  NoiseSchedule schedule_;
  DdimSpacing spacing_;
  bool clip_;
  double clip_range_;
};

std::vector<ParamSpec> ddim_params() {
  std::vector<ParamSpec> p = noise_schedule_params();
  p.push_back({"timestep_spacing", ParamType::kString, std::string("trailing"),
               "trailing (first step at K - 1) or leading (last step at 0), as diffusers",
               ParamDomain::one_of({"trailing", "leading"})});
  p.push_back({"clip_sample", ParamType::kBool, true, "clip the predicted x0 each step"});
  p.push_back({"clip_sample_range", ParamType::kDouble, 1.0, "clip x0 to [-range, range]"});
  return p;
}

}  // namespace
}  // namespace efflow

EFFLOW_PLUGIN_LIBRARY("sampler_ddim", "0.1.0",
                      efflow::plugin_entry<efflow::Sampler>(
                          "ddim", "Deterministic DDIM with nfe steps", efflow::ddim_params(),
                          [](const efflow::Params& p) { return new efflow::DdimSampler(p); }))
