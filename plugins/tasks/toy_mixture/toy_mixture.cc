// Toy task "toy_mixture": an unconditional 2-D distribution with six well-separated modes of
// unequal weight and width. A one-step sampler that averages between modes shows up directly
// in the sliced Wasserstein distance.
#include <cmath>
#include <numbers>

#include "efflow/registry/plugin_abi.h"
#include "efflow/sim/toy_task.h"

namespace efflow {
namespace {

class ToyMixture : public ToyTask {
 public:
  explicit ToyMixture(const Params& p) : train_size_(p.get_int("train_size")) {
    mixture_.horizon = p.get_int("horizon");  // ranges declared with the parameters
    const double step = p.get_double("step");
    // Six modes on two rings, irregular weights and widths.
    const double radii[6] = {2.0, 2.0, 2.0, 1.0, 1.0, 1.0};
    const double weights[6] = {0.25, 0.15, 0.2, 0.1, 0.2, 0.1};
    const double stds[6] = {0.12, 0.08, 0.15, 0.1, 0.06, 0.1};
    for (int i = 0; i < 6; ++i) {
      const double a = (i < 3 ? i * 2.0 / 3.0 : (i - 3) * 2.0 / 3.0 + 1.0 / 3.0) * std::numbers::pi;
      mixture_.components.push_back({weights[i], radii[i] * std::cos(a), radii[i] * std::sin(a),
                                     stds[i], step * std::cos(a), step * std::sin(a)});
    }
  }

  std::string name() const override { return "toy_mixture"; }
  PolicyShapes shapes() const override {
    PolicyShapes s;
    s.action_dim = 2;
    s.horizon = mixture_.horizon;
    s.obs_horizon = 1;
    s.action_layout = PlanarLayout::planar2();
    return s;
  }
  ToyBatch training_set(Rng& rng) const override { return {{}, mixture_.sample(train_size_, rng)}; }
  TensorDict evaluation_observations(int64_t, Rng&) const override { return {}; }
  Tensor sample_actions(const TensorDict&, int64_t rows, Rng& rng) const override {
    return mixture_.sample(rows, rng);
  }

 private:
  MixtureSequence2D mixture_;
  int64_t train_size_;
};

}  // namespace
}  // namespace efflow

EFFLOW_PLUGIN_LIBRARY(
    "task_toy_mixture", "0.1.0",
    efflow::plugin_entry<efflow::ToyTask>(
        "toy_mixture", "Unconditional 2-D mixture of six separated modes",
        std::vector<efflow::ParamSpec>{
            {"horizon", efflow::ParamType::kInt, int64_t{1}, "steps per action sequence",
             efflow::ParamDomain::at_least(1).and_at_most(10000000)},
            {"step", efflow::ParamType::kDouble, 0.1, "per-step drift along each mode's direction"},
            {"train_size", efflow::ParamType::kInt, int64_t{20000}, "training samples",
             efflow::ParamDomain::at_least(1).and_at_most(10000000)}},
        [](const efflow::Params& p) { return new efflow::ToyMixture(p); }))
