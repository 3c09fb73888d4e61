// Objective "consistency_fm": consistency flow matching (Yang et al.), the EquiCFM ablation.
// The time axis is cut into `segments`; within the segment ending at s,
//   f_t = x_t + (s - t) v_t,   f_r = x_r + (s - r) v_r if r < boundary, else x at s on the path,
//   loss = mean_b( mean(|f_t - f_r|^2) + alpha * mask * mean(|v_t - v_r|^2) )
// with r = min(t + delta, 1) and the velocity term kept only where s - t > 1.01 delta.
// The policy version of the reference does not detach v_r (default); the original paper's code
// evaluates it without gradient (detach_r: true).
#include <algorithm>
#include <cmath>

#include "efflow/policy/flow_path.h"
#include "efflow/policy/objective.h"
#include "efflow/registry/plugin_abi.h"
#include "efflow/tensor/autograd.h"
#include "efflow/tensor/ops.h"

namespace efflow {
namespace {

class ConsistencyFlowMatching : public Objective {
 public:
  explicit ConsistencyFlowMatching(const Params& p)
      : times_(FlowTimeDistribution::from_params(p)),
        time_scale_(p.get_double("time_embedding_scale")),
        segments_(p.get_int("segments")),
        boundary_(p.get_double("boundary")),
        delta_(p.get_double("delta")),
        alpha_(p.get_double("alpha")),
        detach_r_(p.get_bool("detach_r")) {}

  LossTerms loss(const VelocityField& field, const Tensor& x1, const Tensor& condition, Rng& rng,
                 const TrainingProgress&) const override {
    const int64_t batch = x1.size(0);
    const DType dtype = x1.dtype();
    const Tensor x0 = Tensor::randn(x1.shape(), rng, dtype);
    const Tensor t = times_.sample(batch, rng, dtype);
    const Tensor r = clamp(t + delta_, 0.0, 1.0);

    // Per sample: the end s of t's segment (searchsorted left on linspace(0, 1, segments + 1),
    // index clamped to >= 1), whether r is before the boundary, and the velocity-term mask.
    const std::vector<double> tv = t.to_vector(), rv = r.to_vector();
    std::vector<double> seg_end(batch), r_inside(batch), far_mask(batch);
    for (int64_t b = 0; b < batch; ++b) {
      const int64_t index = std::clamp<int64_t>(
          static_cast<int64_t>(std::ceil(tv[b] * segments_ - 1e-12)), 1, segments_);
      seg_end[b] = static_cast<double>(index) / segments_;
      r_inside[b] = rv[b] < boundary_ ? 1.0 : 0.0;
      far_mask[b] = (seg_end[b] - tv[b]) > 1.01 * delta_ ? 1.0 : 0.0;
    }
    auto column = [&](const std::vector<double>& v) {
      return per_sample(Tensor::from_vector({batch}, std::span<const double>(v)).to(dtype),
                        x1.dim());
    };
    const Tensor s = column(seg_end), inside = column(r_inside);
    const Tensor mask = Tensor::from_vector({batch}, std::span<const double>(far_mask)).to(dtype);

    const Tensor x_t = flow_interpolate(x0, x1, t);
    const Tensor x_r = flow_interpolate(x0, x1, r);
    const Tensor x_at_s = x0 + s * (x1 - x0);
    const Tensor v_t = field.forward(x_t, t, condition);
    Tensor v_r;
    if (detach_r_) {
      NoGradGuard no_grad;
      v_r = field.forward(x_r, r, condition);
    } else {
      v_r = field.forward(x_r, r, condition);
    }
    const Tensor tb = per_sample(t, x1.dim()), rb = per_sample(r, x1.dim());
    const Tensor f_t = x_t + (s - tb) * v_t;
    const Tensor f_r = inside * (x_r + (s - rb) * v_r) + (1.0 - inside) * x_at_s;
    const Tensor loss_f = per_sample_mean(square(f_t - f_r));
    const Tensor loss_v = per_sample_mean(square(v_t - v_r)) * mask;
    Tensor total = mean(loss_f + loss_v * alpha_);
    return {total, {{"consistency", mean(loss_f)}, {"velocity", mean(loss_v)}}};
  }
  std::string default_sampler() const override { return "euler"; }
  double time_embedding_scale() const override { return time_scale_; }
  bool supports_clean_action_prediction() const override { return true; }

 private:
  FlowTimeDistribution times_;
  double time_scale_;
  int64_t segments_;
  double boundary_, delta_, alpha_;
  bool detach_r_;
};

std::vector<ParamSpec> consistency_params() {
  std::vector<ParamSpec> specs = flow_time_param_specs();
  const std::vector<ParamSpec> own = {
      {"segments", ParamType::kInt, int64_t{2}, "number of time segments (boundaries linspace)",
       ParamDomain::at_least(1).and_at_most(65536)},
      {"boundary", ParamType::kDouble, 1.0,
       "r at or past this uses the path point at the segment end"},
      {"delta", ParamType::kDouble, 0.01, "r = min(t + delta, 1)",
       ParamDomain::above(0.0).and_below(1.0)},
      {"alpha", ParamType::kDouble, 1e-5, "weight of the velocity consistency term",
       ParamDomain::at_least(0.0)},
      {"detach_r", ParamType::kBool, false,
       "evaluate v_r without gradient (original paper's code); false as the policy code"},
  };
  specs.insert(specs.end(), own.begin(), own.end());
  return specs;
}

}  // namespace
}  // namespace efflow

EFFLOW_PLUGIN_LIBRARY("objective_consistency_fm", "0.1.0",
                      efflow::plugin_entry<efflow::Objective>(
                          "consistency_fm", "Consistency flow matching (EquiCFM ablation)",
                          efflow::consistency_params(), [](const efflow::Params& p) {
                            return new efflow::ConsistencyFlowMatching(p);
                          }))
