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
//
// Options beyond the reference (defaults reproduce it): the t schedule and time_embedding_scale
// of every flow objective (flow_path.h); a lambda schedule over training steps (lambda_scale is
// multiplied by 0 for lambda_warmup_steps, then by a ramp 0 -> 1 over lambda_ramp_steps), so the
// field can learn the data before the regulariser flattens it; detach_r (v_r without gradient,
// paper form only: the reference form's data term is v_r's own).
#include <algorithm>
#include <string>

#include "efflow/policy/flow_path.h"
#include "efflow/policy/objective.h"
#include "efflow/registry/plugin_abi.h"
#include "efflow/tensor/autograd.h"
#include "efflow/tensor/ops.h"

namespace efflow {
namespace {

enum class FaboForm { kReference, kPaper };

class FlowAccelerationBound : public Objective {
 public:
  explicit FlowAccelerationBound(const Params& p)
      : times_(FlowTimeDistribution::from_params(p)),
        time_scale_(p.get_double("time_embedding_scale")),
        delta_t_(p.get_double("delta_t")),
        lambda_scale_(p.get_double("lambda_scale")),
        data_weight_(p.get_double("data_weight")),
        lambda_warmup_steps_(p.get_int("lambda_warmup_steps")),
        lambda_ramp_steps_(p.get_int("lambda_ramp_steps")),
        detach_r_(p.get_bool("detach_r")) {
    // form and delta_t are checked against their declared domains before this runs.
    form_ = p.get_string("form") == "paper" ? FaboForm::kPaper : FaboForm::kReference;
    if (detach_r_ && form_ == FaboForm::kReference) {
      throw UserError(
          "detach_r: the reference form takes its data term at r, so a detached v_r would "
          "leave it without gradient; use form: paper with detach_r");
    }
  }

  LossTerms loss(const VelocityField& field, const Tensor& x1, const Tensor& condition, Rng& rng,
                 const TrainingProgress& progress) const override {
    const int64_t batch = x1.size(0);
    const Tensor x0 = Tensor::randn(x1.shape(), rng, x1.dtype());
    const Tensor t = times_.sample(batch, rng, x1.dtype());
    const Tensor r = clamp(t + delta_t_, 0.0, 1.0);
    const Tensor target = x1 - x0;
    const Tensor v_t = field.forward(flow_interpolate(x0, x1, t), t, condition);
    Tensor v_r;
    if (detach_r_) {
      NoGradGuard no_grad;
      v_r = field.forward(flow_interpolate(x0, x1, r), r, condition);
    } else {
      v_r = field.forward(flow_interpolate(x0, x1, r), r, condition);
    }
    const Tensor one_minus_t = 1.0 - per_sample(t, x1.dim());
    const Tensor accel = mean(square(one_minus_t) * square(v_t - v_r));
    const double lambda = lambda_scale_ * lambda_factor(progress.step);
    Tensor data, total;
    if (form_ == FaboForm::kReference) {
      data = mse_loss(v_r, target);
      total = data * (data_weight_ * 2.0 * delta_t_ * delta_t_) + accel * lambda;
    } else {
      data = mse_loss(v_t, target);
      total = data * data_weight_ + accel * (lambda / (delta_t_ * delta_t_));
    }
    LossTerms out{total, {{"data", data}, {"acceleration", accel / (delta_t_ * delta_t_)}}};
    if (has_lambda_schedule()) {
      out.terms.emplace_back("lambda_factor",
                             Tensor::scalar(lambda_factor(progress.step), x1.dtype()));
    }
    return out;
  }
  std::string default_sampler() const override { return "euler"; }
  double time_embedding_scale() const override { return time_scale_; }
  bool supports_clean_action_prediction() const override { return true; }
  void check_run_length(int64_t total_steps) const override {
    const int64_t schedule = lambda_warmup_steps_ + lambda_ramp_steps_;
    if (total_steps > 0 && schedule > total_steps) {
      throw UserError("lambda_warmup_steps: the warm-up and ramp (" +
                      std::to_string(lambda_warmup_steps_) + " + " +
                      std::to_string(lambda_ramp_steps_) + " steps) are longer than the run (" +
                      std::to_string(total_steps) + " steps): lambda would never reach its scale");
    }
  }

 private:
  bool has_lambda_schedule() const { return lambda_warmup_steps_ > 0 || lambda_ramp_steps_ > 0; }
  // 0 during the warm-up, then linear to 1 over the ramp (a ramp of 0 steps is a switch).
  double lambda_factor(int64_t step) const {
    if (step < lambda_warmup_steps_) return 0.0;
    if (lambda_ramp_steps_ == 0) return 1.0;
    return std::min(1.0, static_cast<double>(step - lambda_warmup_steps_) /
                             static_cast<double>(lambda_ramp_steps_));
  }

  FlowTimeDistribution times_;
  double time_scale_, delta_t_, lambda_scale_, data_weight_;
  int64_t lambda_warmup_steps_, lambda_ramp_steps_;
  bool detach_r_;
  FaboForm form_ = FaboForm::kReference;
};

std::vector<ParamSpec> fabo_params() {
  std::vector<ParamSpec> specs = flow_time_param_specs();
  const std::vector<ParamSpec> own = {
      {"form", ParamType::kString, std::string("reference"),
       "'reference' (authors' code: 2 dt^2 CFM at r + weighted |v_t - v_r|^2) or 'paper'",
       ParamDomain::one_of({"reference", "paper"})},
      {"delta_t", ParamType::kDouble, 0.01, "time step dt between the two evaluations",
       ParamDomain::above(0.0).and_below(1.0)},
      {"lambda_scale", ParamType::kDouble, 1.0,
       "scale of the acceleration weight lambda(t) = (1 - t)^2", ParamDomain::at_least(0.0)},
      {"data_weight", ParamType::kDouble, 1.0, "extra weight on the data (CFM) term",
       ParamDomain::at_least(0.0)},
      {"lambda_warmup_steps", ParamType::kInt, int64_t{0},
       "training steps with the acceleration term off (lambda 0) before its ramp",
       ParamDomain::between(0, 1e9)},
      {"lambda_ramp_steps", ParamType::kInt, int64_t{0},
       "training steps over which lambda then rises linearly to lambda_scale (0: at once)",
       ParamDomain::between(0, 1e9)},
      {"detach_r", ParamType::kBool, false,
       "evaluate v_r without gradient (form paper only; the reference backpropagates both)"},
  };
  specs.insert(specs.end(), own.begin(), own.end());
  return specs;
}

}  // namespace
}  // namespace efflow

EFFLOW_PLUGIN_LIBRARY("objective_fabo", "0.1.0",
                      efflow::plugin_entry<efflow::Objective>(
                          "fabo", "Flow matching + flow acceleration upper bound (EfficientFlow)",
                          efflow::fabo_params(), [](const efflow::Params& p) {
                            return new efflow::FlowAccelerationBound(p);
                          }))
