// Sampler "ddpm": the full ancestral DDPM chain (diffusers' DDPMScheduler.step with epsilon
// prediction, variance "fixed_small" and clip_sample), K = num_train_steps evaluations. It
// always runs the whole chain: nfe must be K (or 0 for "all").
#include <cmath>

#include "efflow/policy/flow_path.h"
#include "efflow/policy/noise_schedule.h"
#include "efflow/policy/sampler.h"
#include "efflow/registry/plugin_abi.h"
#include "efflow/tensor/ops.h"

namespace efflow {
namespace {

class DdpmSampler : public Sampler {
 public:
  explicit DdpmSampler(const Params& p)
      : schedule_(NoiseSchedule::from_params(p, "ddpm sampler")),
        clip_(p.get_bool("clip_sample")),
        clip_range_(p.get_double("clip_sample_range")) {}

  Tensor sample(const VelocityField& field, const Tensor& condition, const Tensor& x0, int nfe,
                Rng& rng, SampleTrace* trace) const override {
    const int steps = schedule_.steps();
    if (nfe != 0 && nfe != steps) {
      throw UserError("ddpm sampler: runs all " + std::to_string(steps) + " steps; nfe must be " +
                      std::to_string(steps) + " (or use ddim), got " + std::to_string(nfe));
    }
    const int64_t batch = x0.size(0);
    Tensor x = x0;
    for (int k = steps - 1; k >= 0; --k) {
      const Tensor eps = field.forward(x, Tensor::full({batch}, k, x0.dtype()), condition);
      if (trace) {
        // The state fed at timestep k sits at path time 1 - (k + 1)/K (SampleTrace).
        trace->times.push_back(1.0 - static_cast<double>(k + 1) / steps);
        trace->states.push_back(x);
        trace->outputs.push_back(eps);
      }
      const double abar = schedule_.alphas_cumprod[k];
      const double abar_prev = k > 0 ? schedule_.alphas_cumprod[k - 1] : 1.0;
      const double beta_prod = 1.0 - abar, beta_prod_prev = 1.0 - abar_prev;
      const double alpha = abar / abar_prev, beta = 1.0 - alpha;
      Tensor pred_x0 = (x - eps * std::sqrt(beta_prod)) * (1.0 / std::sqrt(abar));
      if (clip_) pred_x0 = clamp(pred_x0, -clip_range_, clip_range_);
      const double coef_x0 = std::sqrt(abar_prev) * beta / beta_prod;
      const double coef_xt = std::sqrt(alpha) * beta_prod_prev / beta_prod;
      x = pred_x0 * coef_x0 + x * coef_xt;
      if (k > 0) {
        const double variance = std::max(beta_prod_prev / beta_prod * beta, 1e-20);
        x = x + Tensor::randn(x.shape(), rng, x.dtype()) * std::sqrt(variance);
      }
    }
    if (trace) {
      trace->times.push_back(1.0);
      trace->states.push_back(x);
    }
    return x;
  }

 private:
  NoiseSchedule schedule_;
  bool clip_;
  double clip_range_;
};

std::vector<ParamSpec> ddpm_sampler_params() {
  std::vector<ParamSpec> p = noise_schedule_params();
  p.push_back({"clip_sample", ParamType::kBool, true, "clip the predicted x0 each step"});
  p.push_back({"clip_sample_range", ParamType::kDouble, 1.0, "clip x0 to [-range, range]"});
  return p;
}

}  // namespace
}  // namespace efflow

EFFLOW_PLUGIN_LIBRARY("sampler_ddpm", "0.1.0",
                      efflow::plugin_entry<efflow::Sampler>(
                          "ddpm", "Ancestral DDPM chain (all steps, fixed_small variance)",
                          efflow::ddpm_sampler_params(),
                          [](const efflow::Params& p) { return new efflow::DdpmSampler(p); }))
