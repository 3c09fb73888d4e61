// What the field's network predicts, and how that becomes the velocity the flow objectives train
// and the samplers integrate. The paper's networks predict the velocity itself. A network that
// predicts the clean actions x1 instead (as in x-prediction / "JiT"-style flow models) is read
// as the velocity v = (F(x_t, t) - x_t) / max(1 - t, clamp), so every flow objective and sampler
// works unchanged with either. Why it matters here: Euler at NFE 1 returns x_eps + v(x_eps, eps)
// (the reference's step of 1 from t = eps), which for a clean-action network is
// F(x_eps, eps) + eps / (1 - eps) (F - x_eps): the one-step map is the network's own output, to
// 1%, rather than a long extrapolation of a velocity (benchmarks/results/one_step.md).
//
// Chosen in the config as policy.prediction (velocity | clean_action) and
// policy.prediction_clamp; the Policy wraps any field plugin, so the option is shared by unet1d,
// equi_unet1d and mlp (and out-of-tree fields) instead of being copied into each.
#pragma once

#include <memory>
#include <string>

#include "efflow/policy/velocity_field.h"

namespace efflow {

enum class PredictionTarget { kVelocity, kCleanAction };

struct FieldPrediction {
  PredictionTarget target = PredictionTarget::kVelocity;
  // The smallest 1 - t the clean-action difference is divided by (near t = 1, where x_t is
  // already the data and the division would blow up the network's error).
  double clamp = 0.05;
};

// "velocity" or "clean_action"; throws UserError naming the value otherwise.
EFFLOW_EXPORT PredictionTarget prediction_target_from_string(const std::string& name);
EFFLOW_EXPORT std::string to_string(PredictionTarget target);
// What a clean-action prediction asks of the objective, for the errors that refuse it (the
// config check and the Policy itself).
EFFLOW_EXPORT std::string clean_action_requirement();

// The velocity of a network F that predicts clean actions (time in the flow convention:
// t = 0 noise, t = 1 data). It holds no parameters: the network stays registered where it is
// (PolicyNetwork's "field"), so checkpoints are the same for both targets.
class EFFLOW_EXPORT CleanActionVelocity final : public VelocityField {
 public:
  CleanActionVelocity(std::shared_ptr<const VelocityField> network, double clamp);
  std::string type_name() const override { return "CleanActionVelocity"; }
  // The network is built by the Policy before it is wrapped; building the wrapper is a bug.
  void build(const PolicyShapes& shapes, const ConditionSpec& condition, Rng& rng) override;
  Tensor forward(const Tensor& x, const Tensor& t, const Tensor& condition,
                 const Tensor& r = Tensor()) const override;
  bool accepts_second_time() const override { return network_->accepts_second_time(); }

 private:
  std::shared_ptr<const VelocityField> network_;
  double clamp_;
};

// The one-step estimate of the clean actions from x_t: D = x_t + (1 - t) v(x_t, t), the point
// Euler reaches from (x_t, t) in one step (at t = eps, the whole NFE-1 sample). For a
// clean-action network with 1 - t >= clamp it is the network's output. Without gradient.
EFFLOW_EXPORT Tensor one_step_estimate(const VelocityField& velocity, const Tensor& x_t,
                                       const Tensor& t, const Tensor& condition);

}  // namespace efflow
