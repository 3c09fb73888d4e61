// The one-step diagnostics (core/train/diagnostics.h) on fields whose answers are known in
// closed form, with identity normalisers and held-out rows given here:
//   v = (a - x) / (1 - t): the one-step estimate is a from every x_t, so its bias is |a - x1|^2
//                          and it does not vary with the noise;
//   v = 0:                 the estimate is x_t itself, t x1 + (1 - t) x0, so the bias is
//                          (1 - t)^2 |x1|^2 and the variance (1 - t)^2 (unit noise); a sample
//                          at any NFE is the noise, whose error to x1 is |x1|^2 + 1, spread 1,
//                          and whose gripper command has the demonstration's sign half the time.
// Measuring twice gives the same numbers (its own generator).
#include "efflow/train/diagnostics.h"

#include <gtest/gtest.h>

#include <cmath>
#include <nlohmann/json.hpp>
#include <optional>

#include "../support/no_condition_encoder.h"
#include "efflow/policy/pose.h"
#include "efflow/registry/registry.h"
#include "efflow/tensor/ops.h"

namespace efflow {
namespace {

constexpr int64_t kWindows = 6, kHorizon = 4;

using test_support::NoCondition;

// v = (target - x) / (1 - t) with a constant target, or v = 0.
class KnownField : public VelocityField {
 public:
  explicit KnownField(std::optional<double> target) : target_(target) {}
  std::string type_name() const override { return "KnownField"; }
  void build(const PolicyShapes&, const ConditionSpec&, Rng&) override {}
  Tensor forward(const Tensor& x, const Tensor& t, const Tensor&, const Tensor&) const override {
    if (!target_) return Tensor::zeros(x.shape(), x.dtype());
    Shape per_row(x.dim(), 1);
    per_row[0] = x.size(0);
    return (Tensor::full(x.shape(), *target_, x.dtype()) - x) / reshape(1.0 - t, per_row);
  }

 private:
  std::optional<double> target_;
};

// Held-out rows with fixed 10-D pose actions and no observations.
class FixedRows : public DataSource {
 public:
  FixedRows() {
    shapes_.action_dim = kPoseActionDim;
    shapes_.horizon = kHorizon;
    shapes_.obs_horizon = 1;
    shapes_.action_layout = PlanarLayout::pose10();
    Rng rng(3);
    actions_ = Tensor::uniform({kWindows, kHorizon, kPoseActionDim}, -1, 1, rng);
  }
  std::string description() const override { return "fixed rows"; }
  const PolicyShapes& shapes() const override { return shapes_; }
  NormalizationPlan action_plan() const override {
    return NormalizationPlan::from_layout(shapes_.action_layout);
  }
  std::map<std::string, NormalizationPlan> observation_plans() const override { return {}; }
  int64_t size() const override { return kWindows; }
  const Tensor& actions() const { return actions_; }

 protected:
  TrainingRows gather(std::span<const int64_t> indices, Rng*, bool) const override {
    return {{}, index_select(actions_, 0, std::vector<int64_t>(indices.begin(), indices.end()))};
  }

 private:
  PolicyShapes shapes_;
  Tensor actions_;
};

Policy known_policy(const FixedRows& rows, std::optional<double> target) {
  PolicyComponents c;
  c.encoder = std::make_shared<NoCondition>();
  c.field = std::make_shared<KnownField>(target);
  c.objective =
      Registry::global().create<Objective>("cfm", std::map<std::string, ParamValue>{}, "cfm");
  c.sampler =
      Registry::global().create<Sampler>("euler", std::map<std::string, ParamValue>{}, "euler");
  Rng rng(0);
  return Policy(std::move(c), rows.shapes(), rng);  // identity normalisers
}

OneStepProbeOptions options(int64_t draws) {
  OneStepProbeOptions o;
  o.windows = kWindows;
  o.draws = draws;
  o.times = {0.01, 0.5, 0.9};
  o.nfe = {1, 3};
  return o;
}

double mean_square(const std::vector<double>& v, double shift = 0) {
  double s = 0;
  for (double x : v) s += (x - shift) * (x - shift);
  return s / static_cast<double>(v.size());
}

TEST(OneStepDiagnostics, AFieldThatPointsAtOneActionHasOnlyBias) {
  const FixedRows rows;
  const Policy policy = known_policy(rows, 0.3);
  const OneStepDiagnostics d = OneStepProbe(rows, options(4)).measure(policy);
  ASSERT_EQ(d.per_time.size(), 3u);
  const double bias = mean_square(rows.actions().to_vector(), 0.3);
  for (const OneStepTimeError& e : d.per_time) {
    EXPECT_NEAR(e.bias, bias, 1e-6) << e.t;
    EXPECT_NEAR(e.variance, 0.0, 1e-10) << e.t;
  }
  // Euler (the reference's: steps of 1 / NFE from t = eps) with this field lands within
  // eps / (1 - eps) of the way back from 0.3: the samples keep 1e-4 of the noise's variance.
  for (const OneStepSampleError& s : d.per_nfe) {
    EXPECT_NEAR(s.error, bias, 0.01) << s.nfe;
    EXPECT_LT(s.spread, 2e-4) << s.nfe;
    // Every predicted gripper command is +0.3: wrong where the demonstration's is negative.
    const std::vector<double> a = rows.actions().to_vector();
    int64_t negative = 0;
    for (size_t i = kPoseActionDim - 1; i < a.size(); i += kPoseActionDim) negative += a[i] <= 0;
    EXPECT_DOUBLE_EQ(s.gripper_error, static_cast<double>(negative) / (kWindows * kHorizon));
  }
}

TEST(OneStepDiagnostics, AZeroFieldSplitsIntoTheNoiseAndTheMissingData) {
  const FixedRows rows;
  const Policy policy = known_policy(rows, std::nullopt);
  const int64_t draws = 400;
  const OneStepProbe probe(rows, options(draws));
  const OneStepDiagnostics d = probe.measure(policy);
  const double x1_square = mean_square(rows.actions().to_vector());
  for (const OneStepTimeError& e : d.per_time) {
    const double keep = (1 - e.t) * (1 - e.t);
    // The mean of `draws` noise draws is not exactly 0: its square adds keep / draws to the
    // bias, and its product with x1 makes the rest vary by about 0.004 keep.
    EXPECT_NEAR(e.bias, keep * x1_square + keep / draws, 0.02 * keep) << e.t;
    // Variance with the draws' own mean: (draws - 1) / draws of the noise's, within sampling.
    EXPECT_NEAR(e.variance, keep * (draws - 1.0) / draws, 0.03 * keep) << e.t;
  }
  ASSERT_EQ(d.per_nfe.size(), 2u);
  for (const OneStepSampleError& s : d.per_nfe) {
    EXPECT_NEAR(s.error, x1_square + 1.0, 0.05) << s.nfe;
    EXPECT_NEAR(s.spread, 1.0, 0.05) << s.nfe;
    EXPECT_NEAR(s.gripper_error, 0.5, 0.05) << s.nfe;
  }
  // Its own generator: the same numbers again, and in the JSON that training logs.
  const OneStepDiagnostics again = probe.measure(policy);
  EXPECT_EQ(again.per_time.front().bias, d.per_time.front().bias);
  EXPECT_EQ(again.per_nfe.back().error, d.per_nfe.back().error);
  const nlohmann::json j = nlohmann::json::parse(one_step_diagnostics_json(d));
  EXPECT_DOUBLE_EQ(j["t"]["0.5"]["variance"].get<double>(), d.per_time[1].variance);
  EXPECT_DOUBLE_EQ(j["nfe"]["3"]["gripper_error"].get<double>(), d.per_nfe[1].gripper_error);
}

TEST(OneStepDiagnostics, AnEmptyHeldOutSetIsAUserError) {
  class Empty : public FixedRows {
    int64_t size() const override { return 0; }
  };
  EXPECT_THROW(OneStepProbe(Empty(), options(2)), UserError);
}

}  // namespace
}  // namespace efflow
