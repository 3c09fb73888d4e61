#include "efflow/policy/flow_path.h"

#include <cmath>
#include <numeric>

#include "efflow/tensor/autograd.h"
#include "efflow/tensor/ops.h"

namespace efflow {

Tensor sample_flow_time(int64_t batch, double eps, Rng& rng, DType dtype) {
  return Tensor::uniform({batch}, 0.0, 1.0, rng, dtype) * (1.0 - eps) + eps;
}

FlowTimeDistribution FlowTimeDistribution::from_params(const Params& p) {
  FlowTimeDistribution d;
  d.eps = p.get_double("eps");
  const std::string kind = p.get_string("t_schedule");  // checked against its choices
  d.kind = kind == "logit_normal"       ? Kind::kLogitNormal
           : kind == "near_eps_mixture" ? Kind::kNearEpsMixture
                                        : Kind::kUniform;
  d.logit_mean = p.get_double("t_logit_mean");
  d.logit_std = p.get_double("t_logit_std");
  d.near_eps_fraction = p.get_double("t_near_eps_fraction");
  d.near_eps_width = p.get_double("t_near_eps_width");
  return d;
}

Tensor FlowTimeDistribution::sample(int64_t batch, Rng& rng, DType dtype) const {
  if (kind == Kind::kUniform) return sample_flow_time(batch, eps, rng, dtype);
  std::vector<double> t(static_cast<size_t>(batch));
  for (double& value : t) {
    double u;  // in [0, 1]: where t sits between eps and 1
    if (kind == Kind::kLogitNormal) {
      u = 1.0 / (1.0 + std::exp(-(logit_mean + logit_std * rng.normal())));
    } else if (rng.uniform() < near_eps_fraction) {
      u = std::min(1.0, near_eps_width / (1.0 - eps)) * rng.uniform();
    } else {
      u = rng.uniform();
    }
    value = eps + (1.0 - eps) * u;
  }
  return Tensor::from_vector({batch}, std::span<const double>(t)).to(dtype);
}

ParamSpec time_embedding_scale_param_spec() {
  return {"time_embedding_scale", ParamType::kDouble, 99.0,
          "time is multiplied by this before the field's sinusoidal embedding (top frequency 1): "
          "99 is the reference's. A two-time objective (fabo, consistency_fm) needs "
          "scale x delta_t << 1, or its difference of the two evaluations is not local: at 99 "
          "and delta_t 0.01 the top frequency turns 0.99 rad between them; 1 to 10 keep it local",
          ParamDomain::above(0.0)};
}

std::vector<ParamSpec> flow_time_param_specs() {
  return {
      {"eps", ParamType::kDouble, 0.01, "smallest time drawn (t = 0 is noise, 1 is data)",
       ParamDomain::at_least(0.0).and_below(1.0)},
      {"t_schedule", ParamType::kString, std::string("uniform"),
       "training times on [eps, 1]: 'uniform' (reference), 'logit_normal' (t_logit_mean, "
       "t_logit_std) or 'near_eps_mixture' (t_near_eps_fraction of the batch in "
       "[eps, eps + t_near_eps_width], the one-step map's start)",
       ParamDomain::one_of({"uniform", "logit_normal", "near_eps_mixture"})},
      {"t_logit_mean", ParamType::kDouble, 0.0, "logit_normal: mean of the logit"},
      {"t_logit_std", ParamType::kDouble, 1.0, "logit_normal: std of the logit",
       ParamDomain::above(0.0)},
      {"t_near_eps_fraction", ParamType::kDouble, 0.25,
       "near_eps_mixture: share of the batch drawn near eps", ParamDomain::between(0.0, 1.0)},
      {"t_near_eps_width", ParamType::kDouble, 0.05,
       "near_eps_mixture: width of the interval above eps", ParamDomain::above(0.0).and_below(1.0)},
      time_embedding_scale_param_spec(),
  };
}

Tensor per_sample(const Tensor& t, int64_t rank) {
  Shape shape(rank, 1);
  shape[0] = t.numel();
  return reshape(t, shape);
}

Tensor flow_interpolate(const Tensor& x0, const Tensor& x1, const Tensor& t) {
  const Tensor tb = per_sample(t, x1.dim());
  return x0 + tb * (x1 - x0);
}

Tensor per_sample_mean(const Tensor& x) {
  std::vector<int64_t> axes(x.dim() - 1);
  std::iota(axes.begin(), axes.end(), 1);
  return mean(x, axes);
}

Tensor mean_flow_time_derivative(const VelocityField& field, const Tensor& z, const Tensor& r,
                                 const Tensor& t, const Tensor& condition, const Tensor& v,
                                 double step) {
  EFFLOW_CHECK(step > 0) << "mean_flow_time_derivative: step must be > 0, got " << step;
  NoGradGuard no_grad;
  auto at = [&](double s) { return field.forward(z + v * s, t + s, condition, r); };
  const Tensor d1 = at(step) - at(-step);
  const Tensor d2 = at(2 * step) - at(-2 * step);
  return (d1 * 8.0 - d2) * (1.0 / (12.0 * step));
}

}  // namespace efflow
