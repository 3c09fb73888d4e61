#include "efflow/policy/prediction.h"

#include "efflow/policy/flow_path.h"
#include "efflow/tensor/autograd.h"
#include "efflow/tensor/ops.h"

namespace efflow {

PredictionTarget prediction_target_from_string(const std::string& name) {
  if (name == "velocity") return PredictionTarget::kVelocity;
  if (name == "clean_action") return PredictionTarget::kCleanAction;
  throw UserError("prediction: expected 'velocity' or 'clean_action', got '" + name + "'");
}

std::string to_string(PredictionTarget target) {
  return target == PredictionTarget::kCleanAction ? "clean_action" : "velocity";
}

std::string clean_action_requirement() {
  return "clean_action needs a flow-matching objective whose path runs from noise at t = 0 to "
         "data at t = 1 (cfm, fabo, consistency_fm)";
}

CleanActionVelocity::CleanActionVelocity(std::shared_ptr<const VelocityField> network, double clamp)
    : network_(std::move(network)), clamp_(clamp) {
  EFFLOW_CHECK(network_) << "CleanActionVelocity: no network";
  EFFLOW_CHECK(clamp_ > 0 && clamp_ < 1) << "CleanActionVelocity: clamp " << clamp_;
}

void CleanActionVelocity::build(const PolicyShapes&, const ConditionSpec&, Rng&) {
  EFFLOW_CHECK(false) << "CleanActionVelocity::build: the wrapped network is built by the Policy";
}

Tensor CleanActionVelocity::forward(const Tensor& x, const Tensor& t, const Tensor& condition,
                                    const Tensor& r) const {
  const Tensor clean = network_->forward(x, t, condition, r);
  // t carries no gradient (it is drawn, not learnt), so the clamp's kink costs nothing.
  const Tensor remaining = per_sample(clamp(1.0 - t, clamp_, 1.0), x.dim());
  return (clean - x) / remaining;
}

Tensor one_step_estimate(const VelocityField& velocity, const Tensor& x_t, const Tensor& t,
                         const Tensor& condition) {
  NoGradGuard no_grad;
  const Tensor v = velocity.forward(x_t, t, condition);
  return x_t + per_sample(1.0 - t, x_t.dim()) * v;
}

}  // namespace efflow
