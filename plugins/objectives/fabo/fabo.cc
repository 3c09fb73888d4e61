// Objective "fabo": flow matching with the Flow Acceleration Upper Bound regulariser
// (EfficientFlow). Two evaluations on the SAME conditional path (same x0, x1), at t and at
// r = min(t + dt, 1); neither is detached.
//
//   form "reference" (default; the authors' code):
//     loss = data_weight * 2 dt^2 MSE(v_r, x1 - x0) + lambda_scale * mean((1-t)^2 (v_t - v_r)^2)
//   form "paper" (Eq. in the paper):
//     loss = data_weight * MSE(v_t, x1 - x0) + lambda_scale * mean((1-t)^2 (v_t - v_r)^2) / dt^2
// Divided by dt^2, the reference form is 2 CFM (at r) + (1-t)^2 |acceleration|^2: the data term
// is taken at r, the weight at t.
#include "efflow/policy/flow_path.h"
#include "efflow/policy/objective.h"
#include "efflow/registry/plugin_abi.h"
#include "efflow/tensor/ops.h"

namespace efflow {
namespace {

enum class FaboForm { kReference, kPaper };

class FlowAccelerationBound : public Objective {
 public:
  explicit FlowAccelerationBound(const Params& p)
      : delta_t_(p.get_double("delta_t")),
        eps_(p.get_double("eps")),
        lambda_scale_(p.get_double("lambda_scale")),
        data_weight_(p.get_double("data_weight")) {
    // form and delta_t are checked against their declared domains before this runs.
    form_ = p.get_string("form") == "paper" ? FaboForm::kPaper : FaboForm::kReference;
  }

  LossTerms loss(const VelocityField& field, const Tensor& x1, const Tensor& condition,
                 Rng& rng) const override {
    const int64_t batch = x1.size(0);
    const Tensor x0 = Tensor::randn(x1.shape(), rng, x1.dtype());
    const Tensor t = sample_flow_time(batch, eps_, rng, x1.dtype());
    const Tensor r = clamp(t + delta_t_, 0.0, 1.0);
    const Tensor target = x1 - x0;
    const Tensor v_t = field.forward(flow_interpolate(x0, x1, t), t, condition);
    const Tensor v_r = field.forward(flow_interpolate(x0, x1, r), r, condition);
    const Tensor one_minus_t = 1.0 - per_sample(t, x1.dim());
    const Tensor accel = mean(square(one_minus_t) * square(v_t - v_r));
    Tensor data, total;
    if (form_ == FaboForm::kReference) {
      data = mse_loss(v_r, target);
      total = data * (data_weight_ * 2.0 * delta_t_ * delta_t_) + accel * lambda_scale_;
    } else {
      data = mse_loss(v_t, target);
      total = data * data_weight_ + accel * (lambda_scale_ / (delta_t_ * delta_t_));
    }
    return {total, {{"data", data}, {"acceleration", accel / (delta_t_ * delta_t_)}}};
  }
  std::string default_sampler() const override { return "euler"; }

 private:
  double delta_t_, eps_, lambda_scale_, data_weight_;
  FaboForm form_ = FaboForm::kReference;
};

std::vector<ParamSpec> fabo_params() {
  return {
      {"form", ParamType::kString, std::string("reference"),
       "'reference' (authors' code: 2 dt^2 CFM at r + weighted |v_t - v_r|^2) or 'paper'",
       ParamDomain::one_of({"reference", "paper"})},
      {"delta_t", ParamType::kDouble, 0.01, "time step dt between the two evaluations",
       ParamDomain::above(0.0).and_below(1.0)},
      {"eps", ParamType::kDouble, 0.01, "smallest time drawn: t ~ U(0,1)(1 - eps) + eps",
       ParamDomain::at_least(0.0).and_below(1.0)},
      {"lambda_scale", ParamType::kDouble, 1.0,
       "scale of the acceleration weight lambda(t) = (1 - t)^2", ParamDomain::at_least(0.0)},
      {"data_weight", ParamType::kDouble, 1.0, "extra weight on the data (CFM) term",
       ParamDomain::at_least(0.0)},
  };
}

}  // namespace
}  // namespace efflow

EFFLOW_PLUGIN_LIBRARY("objective_fabo", "0.1.0",
                      efflow::plugin_entry<efflow::Objective>(
                          "fabo", "Flow matching + flow acceleration upper bound (EfficientFlow)",
                          efflow::fabo_params(), [](const efflow::Params& p) {
                            return new efflow::FlowAccelerationBound(p);
                          }))
