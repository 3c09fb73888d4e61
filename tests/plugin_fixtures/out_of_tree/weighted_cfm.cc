// An out-of-tree objective, the example of README.md "Writing an objective plugin": flow
// matching whose per-sample loss is weighted by (1 + gamma t), built against an installed efflow.
#include <efflow/policy/flow_path.h>
#include <efflow/policy/objective.h>
#include <efflow/registry/plugin_abi.h>
#include <efflow/tensor/ops.h>

namespace {

class WeightedFlowMatching : public efflow::Objective {
 public:
  explicit WeightedFlowMatching(const efflow::Params& p) : gamma_(p.get_double("gamma")) {}

  efflow::LossTerms loss(const efflow::VelocityField& field, const efflow::Tensor& x1,
                         const efflow::Tensor& condition, efflow::Rng& rng,
                         const efflow::TrainingProgress&) const override {
    using namespace efflow;
    const Tensor x0 = Tensor::randn(x1.shape(), rng, x1.dtype());
    const Tensor t = sample_flow_time(x1.size(0), /*eps=*/0.01, rng, x1.dtype());
    const Tensor v = field.forward(flow_interpolate(x0, x1, t), t, condition);
    const Tensor per_sample = per_sample_mean(square(v - (x1 - x0)));
    Tensor total = mean(per_sample * (t * gamma_ + 1.0));
    return {total, {{"weighted_cfm", total}}};
  }
  std::string default_sampler() const override { return "euler"; }

 private:
  double gamma_;
};

}  // namespace

EFFLOW_PLUGIN_LIBRARY("oot_objectives", "0.1.0",
                      efflow::plugin_entry<efflow::Objective>(
                          "weighted_cfm", "flow matching weighted by (1 + gamma t)",
                          {{"gamma", efflow::ParamType::kDouble, 1.0, "weight slope in t"}},
                          [](const efflow::Params& p) { return new WeightedFlowMatching(p); }))
