// Sampler "ddim": deterministic DDIM (eta = 0) with nfe evenly spaced steps, as diffusers'
// DDIMScheduler ("leading" spacing, set_alpha_to_one, clip_sample). Pairs with the ddpm objective.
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
        clip_(p.get_bool("clip_sample")),
        clip_range_(p.get_double("clip_sample_range")) {}

  Tensor sample(const VelocityField& field, const Tensor& condition, const Tensor& x0, int nfe,
                Rng& rng, SampleTrace* trace) const override {
    const int steps = schedule_.steps();
    if (nfe < 1 || nfe > steps) {
      throw UserError("ddim sampler: nfe must be in [1, " + std::to_string(steps) + "], got " +
                      std::to_string(nfe));
    }
    const int ratio = steps / nfe;
    const int64_t batch = x0.size(0);
    Tensor x = x0;
    for (int i = nfe - 1; i >= 0; --i) {
      const int k = i * ratio;
      const int k_prev = k - ratio;
      const Tensor eps = field.forward(x, Tensor::full({batch}, k, x0.dtype()), condition);
      if (trace) {
        trace->times.push_back(1.0 - static_cast<double>(k) / steps);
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
    return x;
  }

 private:
  NoiseSchedule schedule_;
  bool clip_;
  double clip_range_;
};

std::vector<ParamSpec> ddim_params() {
  std::vector<ParamSpec> p = noise_schedule_params();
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
