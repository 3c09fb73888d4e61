// Objective "cfm": plain conditional flow matching (the paper's NoAcc ablation):
//   MSE(u(x_t, t), x1 - x0),  x_t = t x1 + (1 - t) x0,  t ~ U(0,1)(1 - eps) + eps.
#include "efflow/policy/flow_path.h"
#include "efflow/policy/objective.h"
#include "efflow/registry/plugin_abi.h"
#include "efflow/tensor/ops.h"

namespace efflow {
namespace {

class ConditionalFlowMatching : public Objective {
 public:
  explicit ConditionalFlowMatching(const Params& p) : eps_(p.get_double("eps")) {}

  LossTerms loss(const VelocityField& field, const Tensor& x1, const Tensor& condition,
                 Rng& rng) const override {
    const Tensor x0 = Tensor::randn(x1.shape(), rng, x1.dtype());
    const Tensor t = sample_flow_time(x1.size(0), eps_, rng, x1.dtype());
    const Tensor v = field.forward(flow_interpolate(x0, x1, t), t, condition);
    Tensor total = mse_loss(v, x1 - x0);
    return {total, {{"cfm", total}}};
  }
  std::string default_sampler() const override { return "euler"; }

 private:
  double eps_;
};

std::vector<ParamSpec> cfm_params() {
  return {{"eps", ParamType::kDouble, 0.01, "smallest time drawn: t ~ U(0,1)(1 - eps) + eps",
           ParamDomain::at_least(0.0).and_below(1.0)}};
}

}  // namespace
}  // namespace efflow

EFFLOW_PLUGIN_LIBRARY(
    "objective_cfm", "0.1.0",
    efflow::plugin_entry<efflow::Objective>("cfm", "Conditional flow matching (NoAcc ablation)",
                                            efflow::cfm_params(), [](const efflow::Params& p) {
                                              return new efflow::ConditionalFlowMatching(p);
                                            }))
