// Objective "meanflow": MeanFlow (Geng et al.), the EquiMF ablation. Its own convention:
//   z_t = (1 - t) x + t e,  v = e - x  (t = 0 data, t = 1 noise),
// and the field predicts the average velocity u(z, r, t) over [r, t]. The target is
//   u_tgt = v - (t - r) du/dt,  du/dt = JVP of u along (dz, dr, dt) = (v, 0, 1),
// held constant (stop-gradient), so the JVP needs no backward pass: it is a five-point finite
// difference in the field's dtype (mean_flow_time_derivative, flow_path.h, says why that and
// not a plain central difference, which is 4% low on the time embedding's top frequencies). (t, r)
// are two logit-normal draws, t the larger; for a fraction of the batch r = t (plain flow
// matching). Loss: mean_b( w_b * mse_b ), w_b = 1/(mse_b + c)^p detached.
#include <algorithm>
#include <cmath>
#include <numeric>

#include "efflow/policy/flow_path.h"
#include "efflow/policy/objective.h"
#include "efflow/registry/plugin_abi.h"
#include "efflow/tensor/autograd.h"
#include "efflow/tensor/ops.h"

namespace efflow {
namespace {

class MeanFlow : public Objective {
 public:
  explicit MeanFlow(const Params& p)
      : mu_(p.get_double("logit_mean")),
        sigma_(p.get_double("logit_std")),
        equal_fraction_(p.get_double("equal_fraction")),
        jvp_step_(p.get_double("jvp_step")),
        weight_eps_(p.get_double("adaptive_eps")),
        weight_power_(p.get_double("adaptive_power")),
        time_scale_(p.get_double("time_embedding_scale")) {}

  LossTerms loss(const VelocityField& field, const Tensor& x, const Tensor& condition, Rng& rng,
                 const TrainingProgress&) const override {
    const int64_t batch = x.size(0);
    const DType dtype = x.dtype();
    std::vector<double> tv(batch), rv(batch);
    for (int64_t b = 0; b < batch; ++b) {
      const double a = logistic(mu_ + sigma_ * rng.normal());
      const double c = logistic(mu_ + sigma_ * rng.normal());
      tv[b] = std::max(a, c);
      rv[b] = std::min(a, c);
    }
    std::vector<int64_t> order(batch);
    std::iota(order.begin(), order.end(), 0);
    for (int64_t i = batch - 1; i > 0; --i) std::swap(order[i], order[rng.uniform_int(0, i + 1)]);
    const int64_t equal = static_cast<int64_t>(equal_fraction_ * batch);
    for (int64_t i = 0; i < equal; ++i) rv[order[i]] = tv[order[i]];
    const Tensor t = Tensor::from_vector({batch}, std::span<const double>(tv)).to(dtype);
    const Tensor r = Tensor::from_vector({batch}, std::span<const double>(rv)).to(dtype);

    const Tensor e = Tensor::randn(x.shape(), rng, dtype);
    const Tensor tb = per_sample(t, x.dim()), rb = per_sample(r, x.dim());
    const Tensor z = (1.0 - tb) * x + tb * e;
    const Tensor v = e - x;
    Tensor target;
    {
      NoGradGuard no_grad;
      const Tensor dudt = mean_flow_time_derivative(field, z, r, t, condition, v, jvp_step_);
      target = v - (tb - rb) * dudt;
    }
    const Tensor u = field.forward(z, t, condition, r);
    const Tensor mse = per_sample_mean(square(u - target));
    Tensor weight;
    {
      NoGradGuard no_grad;
      weight = pow(mse.detach() + weight_eps_, -weight_power_);
    }
    Tensor total = mean(mse * weight);
    return {total, {{"mse", mean(mse)}}};
  }
  std::string default_sampler() const override { return "meanflow"; }
  bool uses_second_time() const override { return true; }
  double time_embedding_scale() const override { return time_scale_; }

 private:
  static double logistic(double x) { return 1.0 / (1.0 + std::exp(-x)); }
  double mu_, sigma_, equal_fraction_, jvp_step_, weight_eps_, weight_power_, time_scale_;
};

std::vector<ParamSpec> meanflow_params() {
  return {
      {"logit_mean", ParamType::kDouble, -0.4, "mean of the logit-normal time draws"},
      {"logit_std", ParamType::kDouble, 1.0, "std of the logit-normal time draws",
       ParamDomain::above(0.0)},
      {"equal_fraction", ParamType::kDouble, 0.25, "fraction of the batch with r = t",
       ParamDomain::between(0.0, 1.0)},
      {"jvp_step", ParamType::kDouble, 1e-3,
       "step h of the five-point JVP stencil (points at +-h, +-2h); smaller suits float64",
       ParamDomain::above(0.0).and_below(0.25)},
      {"adaptive_eps", ParamType::kDouble, 1e-3, "c in the adaptive weight 1/(mse + c)^p",
       ParamDomain::above(0.0)},
      {"adaptive_power", ParamType::kDouble, 0.5, "p in the adaptive weight 1/(mse + c)^p",
       ParamDomain::at_least(0.0)},
      time_embedding_scale_param_spec(),
  };
}

}  // namespace
}  // namespace efflow

EFFLOW_PLUGIN_LIBRARY("objective_meanflow", "0.1.0",
                      efflow::plugin_entry<efflow::Objective>(
                          "meanflow", "MeanFlow average-velocity objective (EquiMF ablation)",
                          efflow::meanflow_params(),
                          [](const efflow::Params& p) { return new efflow::MeanFlow(p); }))
