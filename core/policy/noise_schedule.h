// DDPM noise schedule shared by the ddpm objective and the ddpm / ddim samplers (as diffusers'
// DDPMScheduler / DDIMScheduler with beta_schedule "squaredcos_cap_v2").
#pragma once

#include <string>
#include <vector>

#include "efflow/registry/params.h"
#include "efflow_export.h"

namespace efflow {

struct EFFLOW_EXPORT NoiseSchedule {
  std::vector<double> betas;
  std::vector<double> alphas_cumprod;  // abar_k = prod_{i<=k} (1 - beta_i)

  int steps() const { return static_cast<int>(betas.size()); }
  // "squaredcos_cap_v2" (cosine, Nichol & Dhariwal; beta capped at 0.999) or "linear"
  // (beta_start .. beta_end). UserError naming `context` for an unknown name.
  static NoiseSchedule make(const std::string& name, int steps, double beta_start, double beta_end,
                            const std::string& context);
  // From the parameters of noise_schedule_params().
  static NoiseSchedule from_params(const Params& params, const std::string& context);
};

// The schedule parameters shared by the ddpm objective and the ddpm / ddim samplers (same
// names, same defaults, so one config block fits all three).
EFFLOW_EXPORT std::vector<ParamSpec> noise_schedule_params();

}  // namespace efflow
