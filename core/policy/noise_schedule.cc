#include "efflow/policy/noise_schedule.h"

#include <algorithm>
#include <cmath>
#include <numbers>

#include "efflow/base/error.h"

namespace efflow {

NoiseSchedule NoiseSchedule::make(const std::string& name, int steps, double beta_start,
                                  double beta_end, const std::string& context) {
  if (steps < 1)
    throw UserError(context + ".num_train_steps: expected >= 1, got " + std::to_string(steps));
  NoiseSchedule s;
  if (name == "squaredcos_cap_v2") {
    auto alpha_bar = [](double t) {
      const double c = std::cos((t + 0.008) / 1.008 * std::numbers::pi / 2);
      return c * c;
    };
    for (int i = 0; i < steps; ++i) {
      const double t1 = static_cast<double>(i) / steps, t2 = static_cast<double>(i + 1) / steps;
      s.betas.push_back(std::min(1.0 - alpha_bar(t2) / alpha_bar(t1), 0.999));
    }
  } else if (name == "linear") {
    for (int i = 0; i < steps; ++i) {
      s.betas.push_back(steps == 1 ? beta_start
                                   : beta_start + (beta_end - beta_start) * i / (steps - 1));
    }
  } else {
    throw UserError(context + ".beta_schedule: expected squaredcos_cap_v2 or linear, got '" + name +
                    "'");
  }
  double prod = 1.0;
  for (double b : s.betas) {
    prod *= 1.0 - b;
    s.alphas_cumprod.push_back(prod);
  }
  return s;
}

NoiseSchedule NoiseSchedule::from_params(const Params& p, const std::string& context) {
  return make(p.get_string("beta_schedule"), static_cast<int>(p.get_int("num_train_steps")),
              p.get_double("beta_start"), p.get_double("beta_end"), context);
}

DdimSpacing parse_ddim_spacing(const std::string& name, const std::string& key) {
  if (name == "trailing") return DdimSpacing::kTrailing;
  if (name == "leading") return DdimSpacing::kLeading;
  throw UserError(key + ": expected 'trailing' or 'leading', got '" + name + "'");
}

namespace {
// numpy's round (half to even), so trailing timesteps match diffusers at exact halves
// (K = 100, nfe = 8: 87.5 -> 88, 62.5 -> 62).
double round_half_even(double x) {
  const double r = std::round(x);
  return std::abs(x - std::trunc(x)) == 0.5 ? 2.0 * std::round(x / 2.0) : r;
}
}  // namespace

std::vector<int> ddim_timesteps(int train_steps, int nfe, DdimSpacing spacing) {
  EFFLOW_CHECK(nfe >= 1 && nfe <= train_steps)
      << "ddim_timesteps: nfe " << nfe << " outside [1, " << train_steps << "]";
  std::vector<int> k(nfe);
  if (spacing == DdimSpacing::kTrailing) {
    // The same floating-point values as numpy's arange(K, 0, -K/nfe): start + i * step.
    const double step = -(static_cast<double>(train_steps) / nfe);
    for (int i = 0; i < nfe; ++i) {
      k[i] = static_cast<int>(round_half_even(train_steps + i * step)) - 1;
    }
  } else {
    const int ratio = train_steps / nfe;
    for (int i = 0; i < nfe; ++i) k[i] = (nfe - 1 - i) * ratio;
  }
  return k;
}

std::vector<ParamSpec> noise_schedule_params() {
  return {
      {"num_train_steps", ParamType::kInt, int64_t{100}, "diffusion steps K",
       ParamDomain::at_least(1)},
      {"beta_schedule", ParamType::kString, std::string("squaredcos_cap_v2"),
       "squaredcos_cap_v2 or linear", ParamDomain::one_of({"squaredcos_cap_v2", "linear"})},
      {"beta_start", ParamType::kDouble, 1e-4, "first beta (linear schedule only)",
       ParamDomain::above(0.0).and_below(1.0)},
      {"beta_end", ParamType::kDouble, 0.02, "last beta (linear schedule only)",
       ParamDomain::above(0.0).and_below(1.0)},
  };
}

}  // namespace efflow
