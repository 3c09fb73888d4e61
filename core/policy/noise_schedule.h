// DDPM noise schedule shared by the ddpm objective and the ddpm / ddim samplers (as diffusers'
// DDPMScheduler / DDIMScheduler with beta_schedule "squaredcos_cap_v2").
#pragma once

#include <string>
#include <vector>

#include "efflow/base/params.h"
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

// How DDIM picks its nfe timesteps out of the K training steps (diffusers' timestep_spacing).
//   kTrailing: round_half_even(K - i K/nfe) - 1, i = 0..nfe-1 (numpy: round(arange(K, 0, -K/nfe))
//              - 1): the first step is always K - 1 (pure noise) and the last is the lowest.
//              K = 100: nfe 1 -> [99], 2 -> [99, 49], 3 -> [99, 66, 32].
//   kLeading:  i (K // nfe) for i = nfe-1..0: the last step is always 0, so nfe = 1 evaluates
//              the field only at k = 0 (on pure noise), nfe = 2 feeds pure noise as k = 50.
enum class DdimSpacing { kTrailing, kLeading };
// "trailing" or "leading"; UserError naming `key` otherwise.
EFFLOW_EXPORT DdimSpacing parse_ddim_spacing(const std::string& name, const std::string& key);
// The DDIM timesteps, descending, nfe in [1, train_steps] (EFFLOW_CHECK).
EFFLOW_EXPORT std::vector<int> ddim_timesteps(int train_steps, int nfe, DdimSpacing spacing);

// The schedule parameters shared by the ddpm objective and the ddpm / ddim samplers (same
// names, same defaults, so one config block fits all three).
EFFLOW_EXPORT std::vector<ParamSpec> noise_schedule_params();

}  // namespace efflow
