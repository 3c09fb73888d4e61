// Objective "cfm": plain conditional flow matching (the paper's NoAcc ablation):
//   MSE(u(x_t, t), x1 - x0),  x_t = t x1 + (1 - t) x0,  t ~ U(0,1)(1 - eps) + eps
// (or another t schedule, flow_path.h).
#include "efflow/policy/flow_path.h"
#include "efflow/policy/objective.h"
#include "efflow/registry/plugin_abi.h"
#include "efflow/tensor/ops.h"

namespace efflow {
namespace {

class ConditionalFlowMatching : public Objective {
 public:
  explicit ConditionalFlowMatching(const Params& p)
      : times_(FlowTimeDistribution::from_params(p)),
        time_scale_(p.get_double("time_embedding_scale")) {}

  LossTerms loss(const VelocityField& field, const Tensor& x1, const Tensor& condition, Rng& rng,
                 const TrainingProgress&) const override {
    const Tensor x0 = Tensor::randn(x1.shape(), rng, x1.dtype());
    const Tensor t = times_.sample(x1.size(0), rng, x1.dtype());
    const Tensor v = field.forward(flow_interpolate(x0, x1, t), t, condition);
    Tensor total = mse_loss(v, x1 - x0);
    return {total, {{"cfm", total}}};
  }
  std::string default_sampler() const override { return "euler"; }
  double time_embedding_scale() const override { return time_scale_; }
  bool supports_clean_action_prediction() const override { return true; }

 private:
  FlowTimeDistribution times_;
  double time_scale_;
};

std::vector<ParamSpec> cfm_params() { return flow_time_param_specs(); }

}  // namespace
}  // namespace efflow

EFFLOW_PLUGIN_LIBRARY(
    "objective_cfm", "0.1.0",
    efflow::plugin_entry<efflow::Objective>("cfm", "Conditional flow matching (NoAcc ablation)",
                                            efflow::cfm_params(), [](const efflow::Params& p) {
                                              return new efflow::ConditionalFlowMatching(p);
                                            }))
