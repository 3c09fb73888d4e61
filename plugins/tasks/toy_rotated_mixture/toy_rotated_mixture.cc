// Toy task "toy_rotated_mixture": observation = an angle theta as the unit vector
// (cos theta, sin theta) (a rho_1 field); action = a short 2-D sequence drawn from a fixed,
// asymmetric three-mode mixture rotated by theta. The conditional distribution rotates with the
// observation, so an equivariant field with a Gaussian prior represents it exactly (paper,
// Theorem 1). Training sees only `train_angles` angles; held-out angles measure generalisation.
#include <algorithm>
#include <cmath>
#include <numbers>

#include "efflow/registry/plugin_abi.h"
#include "efflow/sim/toy_task.h"

namespace efflow {
namespace {

constexpr const char* kAngleKey = "angle";

class ToyRotatedMixture : public ToyTask {
 public:
  explicit ToyRotatedMixture(const Params& p)
      : train_angles_(p.get_int("train_angles")),
        samples_per_angle_(p.get_int("samples_per_angle")),
        seed_(static_cast<uint64_t>(p.get_int("angle_seed"))),
        heldout_group_order_(p.get_int("heldout_group_order")) {
    mixture_.horizon = p.get_int("horizon");  // ranges declared with the parameters
    const double step = p.get_double("step");
    // Asymmetric: no rotation maps the mixture to itself, so the angle is identifiable.
    mixture_.components = {{0.5, 1.5, 0.0, 0.12, step, 0.0},
                           {0.3, -0.5, 1.0, 0.08, 0.0, step},
                           {0.2, -0.8, -1.2, 0.15, -step, 0.5 * step}};
    Rng angle_rng(seed_);
    for (int64_t i = 0; i < train_angles_; ++i) {
      angles_.push_back(angle_rng.uniform() * 2 * std::numbers::pi);
    }
  }

  std::string name() const override { return "toy_rotated_mixture"; }
  PolicyShapes shapes() const override {
    PolicyShapes s;
    s.action_dim = 2;
    s.horizon = mixture_.horizon;
    s.obs_horizon = 1;
    s.action_layout = PlanarLayout::planar_sequence(1);
    s.observations[kAngleKey] = ObservationSpec{{2}, PlanarLayout::planar2(), false};
    return s;
  }

  ToyBatch training_set(Rng& rng) const override {
    std::vector<double> angles;
    for (double a : angles_)
      for (int64_t i = 0; i < samples_per_angle_; ++i) angles.push_back(a);
    return {observations_for(angles),
            mixture_.sample(static_cast<int64_t>(angles.size()), rng, angles)};
  }

  TensorDict evaluation_observations(int64_t count, Rng&) const override {
    std::vector<double> angles;
    for (int64_t i = 0; i < count; ++i) angles.push_back(angles_[i % angles_.size()]);
    return observations_for(angles);
  }

  // Held-out angles must not be reachable from a training angle by the symmetry an equivariant
  // model has (rotations by multiples of 2 pi / heldout_group_order): they sit at the centre of
  // the widest gap between the training angles' residues modulo 2 pi / N, spread over the circle
  // by whole multiples of 2 pi / N (which keeps their residue, hence their distance).
  TensorDict heldout_observations(int64_t count, Rng&) const override {
    return observations_for(heldout_angles(count));
  }

  std::vector<double> heldout_orbit_distance_rad(int64_t count) const override {
    std::vector<double> out;
    for (double a : heldout_angles(count)) out.push_back(orbit_distance(a));
    return out;
  }
  int64_t heldout_group_order() const override { return heldout_group_order_; }

  Tensor sample_actions(const TensorDict& observations, int64_t rows, Rng& rng) const override {
    const std::vector<double> v = observations.at(kAngleKey).to_vector();
    EFFLOW_CHECK(static_cast<int64_t>(v.size()) == rows * 2) << "toy_rotated_mixture: rows";
    std::vector<double> angles(rows);
    for (int64_t r = 0; r < rows; ++r) angles[r] = std::atan2(v[2 * r + 1], v[2 * r]);
    return mixture_.sample(rows, rng, angles);
  }

  bool rotatable() const override { return true; }
  TensorDict rotate_observations(const TensorDict& observations, double angle) const override {
    return {{kAngleKey, rotate_planar(observations.at(kAngleKey), PlanarLayout::planar2(), angle)}};
  }
  Tensor rotate_actions(const Tensor& actions, double angle) const override {
    return rotate_planar(actions, PlanarLayout::planar2(), angle);
  }

 private:
  double sector() const { return 2 * std::numbers::pi / static_cast<double>(heldout_group_order_); }

  // Distance of `angle` to the nearest element of the C_N orbit of any training angle.
  double orbit_distance(double angle) const {
    double best = std::numbers::pi;
    for (double a : angles_) {
      const double r = std::remainder(angle - a, sector());  // in [-sector/2, sector/2]
      best = std::min(best, std::abs(r));
    }
    return best;
  }

  std::vector<double> heldout_angles(int64_t count) const {
    const double w = sector();
    std::vector<double> residues;
    for (double a : angles_) residues.push_back(a - w * std::floor(a / w));
    std::sort(residues.begin(), residues.end());
    double best_gap = -1, centre = 0;
    for (size_t i = 0; i < residues.size(); ++i) {
      const double next = i + 1 < residues.size() ? residues[i + 1] : residues[0] + w;
      if (next - residues[i] > best_gap) {
        best_gap = next - residues[i];
        centre = residues[i] + 0.5 * best_gap;
      }
    }
    std::vector<double> out;
    const int64_t n = heldout_group_order_;
    for (int64_t i = 0; i < count; ++i) {
      // Spread over the circle: sector indices 0, n/count, 2n/count, ... (repeats for count > n).
      const int64_t k = (i * n) / count;
      out.push_back(std::fmod(centre + static_cast<double>(k) * w, 2 * std::numbers::pi));
    }
    return out;
  }

  static TensorDict observations_for(const std::vector<double>& angles) {
    std::vector<float> v;
    for (double a : angles) {
      v.push_back(static_cast<float>(std::cos(a)));
      v.push_back(static_cast<float>(std::sin(a)));
    }
    const int64_t n = static_cast<int64_t>(angles.size());
    return {{kAngleKey, Tensor::from_vector({n, 1, 2}, std::span<const float>(v))}};
  }

  MixtureSequence2D mixture_;
  int64_t train_angles_, samples_per_angle_;
  uint64_t seed_;
  int64_t heldout_group_order_;
  std::vector<double> angles_;
};

}  // namespace
}  // namespace efflow

EFFLOW_PLUGIN_LIBRARY(
    "task_toy_rotated_mixture", "0.1.0",
    efflow::plugin_entry<efflow::ToyTask>(
        "toy_rotated_mixture", "2-D mixture sequences rotated by an observed angle",
        std::vector<efflow::ParamSpec>{
            {"horizon", efflow::ParamType::kInt, int64_t{4}, "steps per action sequence",
             efflow::ParamDomain::at_least(1).and_at_most(10000000)},
            {"step", efflow::ParamType::kDouble, 0.15, "per-step drift of each mode"},
            {"train_angles", efflow::ParamType::kInt, int64_t{4}, "distinct training angles",
             efflow::ParamDomain::at_least(1).and_at_most(10000000)},
            {"samples_per_angle", efflow::ParamType::kInt, int64_t{2000},
             "training samples per angle", efflow::ParamDomain::at_least(1).and_at_most(10000000)},
            {"angle_seed", efflow::ParamType::kInt, int64_t{17}, "seed of the training angles"},
            {"heldout_group_order", efflow::ParamType::kInt, int64_t{8},
             "held-out angles keep away from training angles + multiples of 2 pi / N",
             efflow::ParamDomain::at_least(1).and_at_most(10000000)}},
        [](const efflow::Params& p) { return new efflow::ToyRotatedMixture(p); }))
