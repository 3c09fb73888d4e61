// Objectives and samplers: on tiny fixed inputs and a fixed linear field, each loss equals a
// reference computed here independently with scalar loops (replaying the objective's random
// draws from the same seed), and each loss's gradient passes the gradient check; MeanFlow's
// du/dt against a float64 reference on a real field.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <functional>
#include <limits>
#include <numbers>
#include <numeric>

#include "efflow/policy/flow_path.h"
#include "efflow/policy/objective.h"
#include "efflow/policy/prediction.h"
#include "efflow/policy/sampler.h"
#include "efflow/registry/registry.h"
#include "efflow/tensor/autograd.h"
#include "efflow/tensor/gradcheck.h"
#include "efflow/tensor/ops.h"

namespace efflow {
namespace {

constexpr int64_t kB = 3, kT = 2, kA = 2, kD = kT * kA, kC = 3;

// u(x, t, c, r) = W vec(x) + t a + r b + C c, in float64.
class LinearField : public VelocityField {
 public:
  explicit LinearField(Rng& rng) {
    w_ = register_parameter("w", Tensor::uniform({kD, kD}, -0.5, 0.5, rng, DType::kFloat64));
    a_ = register_parameter("a", Tensor::uniform({kD}, -0.5, 0.5, rng, DType::kFloat64));
    b_ = register_parameter("b", Tensor::uniform({kD}, -0.5, 0.5, rng, DType::kFloat64));
    c_ = register_parameter("c", Tensor::uniform({kD, kC}, -0.5, 0.5, rng, DType::kFloat64));
  }
  std::string type_name() const override { return "LinearField"; }
  void build(const PolicyShapes&, const ConditionSpec&, Rng&) override {}
  bool accepts_second_time() const override { return true; }
  Tensor forward(const Tensor& x, const Tensor& t, const Tensor& cond,
                 const Tensor& r) const override {
    Tensor u = linear(reshape(x, {x.size(0), kD}), w_, Tensor()) + unsqueeze(t, 1) * a_ +
               linear(cond, c_, Tensor());
    if (r.defined()) u = u + unsqueeze(r, 1) * b_;
    return reshape(u, x.shape());
  }
  // The same map on plain vectors, for the references.
  std::vector<double> eval(const std::vector<double>& x, double t, const std::vector<double>& c,
                           double r) const {
    const std::vector<double> w = w_.to_vector(), a = a_.to_vector(), b = b_.to_vector(),
                              cc = c_.to_vector();
    std::vector<double> u(kD);
    for (int64_t i = 0; i < kD; ++i) {
      double s = t * a[i] + r * b[i];
      for (int64_t j = 0; j < kD; ++j) s += w[i * kD + j] * x[j];
      for (int64_t j = 0; j < kC; ++j) s += cc[i * kC + j] * c[j];
      u[i] = s;
    }
    return u;
  }

 private:
  Tensor w_, a_, b_, c_;
};

struct Fixture {
  Rng rng{5};
  LinearField field{rng};
  Tensor x1 = Tensor::uniform({kB, kT, kA}, -1, 1, rng, DType::kFloat64);
  Tensor cond = Tensor::uniform({kB, kC}, -1, 1, rng, DType::kFloat64);
  std::vector<double> row(const Tensor& t, int64_t b, int64_t n) const {
    std::vector<double> v = t.to_vector();
    return {v.begin() + b * n, v.begin() + (b + 1) * n};
  }
};

std::shared_ptr<Objective> objective(const std::string& name,
                                     std::map<std::string, ParamValue> params = {}) {
  return Registry::global().create<Objective>(name, params, "test." + name);
}

std::shared_ptr<Sampler> sampler(const std::string& name) {
  return Registry::global().create<Sampler>(name, std::map<std::string, ParamValue>{},
                                            "test." + name);
}

double loss_of(const Objective& o, const Fixture& f, uint64_t seed) {
  Rng rng(seed);
  return o.loss(f.field, f.x1, f.cond, rng, {}).total.item();
}

// Replays Tensor::randn / sample_flow_time draws.
std::vector<double> normals(Rng& rng, int64_t n) {
  std::vector<double> v(n);
  for (double& x : v) x = rng.normal();
  return v;
}
std::vector<double> flow_times(Rng& rng, double eps) {
  std::vector<double> t(kB);
  for (double& x : t) x = rng.uniform() * (1 - eps) + eps;
  return t;
}

void expect_gradcheck(const Objective& o, Fixture& f, uint64_t seed) {
  GradCheckResult r = gradcheck(
      [&](const std::vector<Tensor>&) {
        Rng rng(seed);
        return o.loss(f.field, f.x1, f.cond, rng, {}).total;
      },
      f.field.parameters());
  EXPECT_TRUE(r.ok) << r.log;
  EXPECT_GT(r.checked, 0);
}

// The gradients of `loss` with respect to the field's parameters, flattened (0 for a parameter
// the loss does not reach: b multiplies r, which most objectives never pass).
std::vector<double> parameter_gradients(Fixture& f, const Tensor& loss) {
  f.field.zero_grad();
  loss.backward();
  std::vector<double> g;
  for (const Tensor& p : f.field.parameters()) {
    const std::vector<double> v =
        p.grad().defined() ? p.grad().to_vector() : std::vector<double>(p.numel(), 0.0);
    g.insert(g.end(), v.begin(), v.end());
  }
  return g;
}

// detach_r: the objective make(detach) (drawing from seed `seed`) against hand_loss(detach), a
// loss built here with v_r detached by hand or not: the same values and gradients both ways,
// and the two gradients differ, so the r-branch does carry gradient when attached.
void expect_detach_r_drops_the_r_gradient(
    Fixture& f, uint64_t seed, const std::function<std::shared_ptr<Objective>(bool)>& make,
    const std::function<Tensor(bool)>& hand_loss) {
  std::vector<std::vector<double>> got;
  for (bool detach : {false, true}) {
    Rng rng(seed);
    const Tensor loss = make(detach)->loss(f.field, f.x1, f.cond, rng, {}).total;
    const Tensor reference = hand_loss(detach);
    EXPECT_NEAR(loss.item(), reference.item(), 1e-12);
    got.push_back(parameter_gradients(f, loss));
    const std::vector<double> want = parameter_gradients(f, reference);
    ASSERT_EQ(got.back().size(), want.size());
    for (size_t i = 0; i < want.size(); ++i) EXPECT_NEAR(got.back()[i], want[i], 1e-12) << detach;
  }
  double difference = 0;
  for (size_t i = 0; i < got[0].size(); ++i) difference += std::abs(got[0][i] - got[1][i]);
  EXPECT_GT(difference, 1e-3);
}

TEST(Objectives, CfmMatchesReference) {
  Fixture f;
  auto o = objective("cfm");
  Rng rng(11);
  const std::vector<double> x0 = normals(rng, kB * kD), t = flow_times(rng, 0.01);
  double sum = 0;
  for (int64_t b = 0; b < kB; ++b) {
    const std::vector<double> x1 = f.row(f.x1, b, kD), c = f.row(f.cond, b, kC);
    std::vector<double> xt(kD);
    for (int64_t i = 0; i < kD; ++i) xt[i] = t[b] * x1[i] + (1 - t[b]) * x0[b * kD + i];
    const std::vector<double> u = f.field.eval(xt, t[b], c, 0);
    for (int64_t i = 0; i < kD; ++i) sum += std::pow(u[i] - (x1[i] - x0[b * kD + i]), 2);
  }
  EXPECT_NEAR(loss_of(*o, f, 11), sum / (kB * kD), 1e-12);
  expect_gradcheck(*o, f, 11);
  EXPECT_EQ(o->default_sampler(), "euler");
}

// FABO in both forms: the data term, the acceleration term and their weights.
double fabo_reference(const Fixture& f, uint64_t seed, bool paper, double dt, double lambda_scale,
                      double data_weight) {
  Rng rng(seed);
  const std::vector<double> x0 = normals(rng, kB * kD), t = flow_times(rng, 0.01);
  double data = 0, accel = 0;
  for (int64_t b = 0; b < kB; ++b) {
    const std::vector<double> x1 = f.row(f.x1, b, kD), c = f.row(f.cond, b, kC);
    const double r = std::min(t[b] + dt, 1.0);
    std::vector<double> xt(kD), xr(kD);
    for (int64_t i = 0; i < kD; ++i) {
      xt[i] = t[b] * x1[i] + (1 - t[b]) * x0[b * kD + i];
      xr[i] = r * x1[i] + (1 - r) * x0[b * kD + i];
    }
    const std::vector<double> vt = f.field.eval(xt, t[b], c, 0), vr = f.field.eval(xr, r, c, 0);
    for (int64_t i = 0; i < kD; ++i) {
      const double target = x1[i] - x0[b * kD + i];
      data += std::pow((paper ? vt[i] : vr[i]) - target, 2);
      accel += std::pow(1 - t[b], 2) * std::pow(vt[i] - vr[i], 2);
    }
  }
  data /= kB * kD;
  accel /= kB * kD;
  return paper ? data_weight * data + lambda_scale * accel / (dt * dt)
               : data_weight * 2 * dt * dt * data + lambda_scale * accel;
}

TEST(Objectives, FaboReferenceFormMatches) {
  Fixture f;
  auto o = objective("fabo");
  EXPECT_NEAR(loss_of(*o, f, 3), fabo_reference(f, 3, false, 0.01, 1.0, 1.0), 1e-14);
  expect_gradcheck(*o, f, 3);
}

TEST(Objectives, FaboPaperFormAndParametersMatch) {
  Fixture f;
  auto o = objective("fabo", {{"form", std::string("paper")},
                              {"delta_t", 0.05},
                              {"lambda_scale", 2.0},
                              {"data_weight", 0.5}});
  EXPECT_NEAR(loss_of(*o, f, 4), fabo_reference(f, 4, true, 0.05, 2.0, 0.5), 1e-10);
  expect_gradcheck(*o, f, 4);
}

TEST(Objectives, FaboRejectsUnknownForm) {
  EXPECT_THROW(objective("fabo", {{"form", std::string("papr")}}), UserError);
}

// The lambda schedule multiplies lambda_scale by 0 during the warm-up, then by a linear ramp
// to 1: at each point the loss is the reference's with lambda_scale scaled by that factor, and
// the factor is logged. Without a schedule nothing extra is logged.
TEST(Objectives, FaboLambdaScheduleScalesTheAccelerationWeight) {
  Fixture f;
  auto o = objective("fabo", {{"lambda_scale", 2.0},
                              {"lambda_warmup_steps", int64_t{10}},
                              {"lambda_ramp_steps", int64_t{20}}});
  const std::vector<std::pair<int64_t, double>> factor_at = {
      {0, 0.0}, {9, 0.0}, {10, 0.0}, {15, 0.25}, {20, 0.5}, {30, 1.0}, {1000, 1.0}};
  for (const auto& [step, factor] : factor_at) {
    Rng rng(3);
    const LossTerms loss = o->loss(f.field, f.x1, f.cond, rng, {.step = step, .total_steps = 40});
    EXPECT_NEAR(loss.total.item(), fabo_reference(f, 3, false, 0.01, 2.0 * factor, 1.0), 1e-14)
        << "step " << step;
    ASSERT_EQ(loss.terms.back().first, "lambda_factor");
    EXPECT_DOUBLE_EQ(loss.terms.back().second.item(), factor) << "step " << step;
  }
  // A ramp of 0 steps switches lambda on when the warm-up ends.
  auto switched = objective("fabo", {{"lambda_warmup_steps", int64_t{5}}});
  Rng before(3), after(3);
  EXPECT_NEAR(switched->loss(f.field, f.x1, f.cond, before, {.step = 4}).total.item(),
              fabo_reference(f, 3, false, 0.01, 0.0, 1.0), 1e-14);
  EXPECT_NEAR(switched->loss(f.field, f.x1, f.cond, after, {.step = 5}).total.item(),
              fabo_reference(f, 3, false, 0.01, 1.0, 1.0), 1e-14);
  Rng plain_rng(3);
  for (const auto& [name, term] :
       objective("fabo")->loss(f.field, f.x1, f.cond, plain_rng, {}).terms) {
    EXPECT_NE(name, "lambda_factor");
  }
}

TEST(Objectives, FaboRefusesAWarmUpLongerThanTheRun) {
  auto o = objective("fabo",
                     {{"lambda_warmup_steps", int64_t{100}}, {"lambda_ramp_steps", int64_t{50}}});
  EXPECT_NO_THROW(o->check_run_length(150));
  EXPECT_NO_THROW(o->check_run_length(0));  // length unknown
  try {
    o->check_run_length(149);
    ADD_FAILURE() << "a schedule of 150 steps passed a run of 149";
  } catch (const UserError& e) {
    EXPECT_EQ(std::string(e.what()).rfind("lambda_warmup_steps: ", 0), 0u) << e.what();
    EXPECT_NE(std::string(e.what()).find("149"), std::string::npos) << e.what();
  }
  EXPECT_NO_THROW(objective("fabo")->check_run_length(1));
}

// detach_r (paper form) leaves the loss unchanged and drops v_r's gradient: it equals the
// gradient of the loss built with v_r detached by hand and differs from the attached one. The
// reference form, whose data term is v_r's, refuses it.
TEST(Objectives, FaboDetachRDropsTheRBranchGradient) {
  Fixture f;
  const double dt = 0.05;
  auto hand_loss = [&](bool detach) {
    Rng rng(4);
    const Tensor x0 = Tensor::randn(f.x1.shape(), rng, DType::kFloat64);
    const Tensor t = sample_flow_time(kB, 0.01, rng, DType::kFloat64);
    const Tensor r = clamp(t + dt, 0.0, 1.0);
    const Tensor v_t = f.field.forward(flow_interpolate(x0, f.x1, t), t, f.cond, Tensor());
    Tensor v_r = f.field.forward(flow_interpolate(x0, f.x1, r), r, f.cond, Tensor());
    if (detach) v_r = v_r.detach();
    const Tensor w = square(1.0 - per_sample(t, 3));
    return mse_loss(v_t, f.x1 - x0) + mean(w * square(v_t - v_r)) * (1.0 / (dt * dt));
  };
  expect_detach_r_drops_the_r_gradient(
      f, 4,
      [&](bool detach) {
        return objective("fabo",
                         {{"form", std::string("paper")}, {"delta_t", dt}, {"detach_r", detach}});
      },
      hand_loss);
  try {
    objective("fabo", {{"detach_r", true}});
    ADD_FAILURE() << "the reference form accepted detach_r";
  } catch (const UserError& e) {
    EXPECT_NE(std::string(e.what()).find("detach_r"), std::string::npos) << e.what();
  }
}

// Every flow objective takes time_embedding_scale (default the reference's 99) and refuses a
// scale that is not a positive finite number. Which of them may train a clean-action field.
TEST(Objectives, TimeEmbeddingScaleIsAnOptionOfEveryFlowObjective) {
  for (const std::string name : {"cfm", "fabo", "consistency_fm", "meanflow"}) {
    EXPECT_EQ(objective(name)->time_embedding_scale(), 99.0) << name;
    EXPECT_EQ(objective(name, {{"time_embedding_scale", 1.0}})->time_embedding_scale(), 1.0)
        << name;
    for (double bad : {0.0, -1.0, std::nan(""), std::numeric_limits<double>::infinity()}) {
      try {
        objective(name, {{"time_embedding_scale", bad}});
        ADD_FAILURE() << name << " accepted time_embedding_scale " << bad;
      } catch (const UserError& e) {
        EXPECT_NE(std::string(e.what()).find("time_embedding_scale"), std::string::npos)
            << e.what();
      }
    }
  }
  EXPECT_TRUE(objective("cfm")->supports_clean_action_prediction());
  EXPECT_TRUE(objective("fabo")->supports_clean_action_prediction());
  EXPECT_TRUE(objective("consistency_fm")->supports_clean_action_prediction());
  EXPECT_FALSE(objective("ddpm")->supports_clean_action_prediction());
  EXPECT_FALSE(objective("meanflow")->supports_clean_action_prediction());
}

// The t schedules: uniform replays sample_flow_time's draws exactly (so the reference's runs are
// unchanged); logit_normal and near_eps_mixture stay in [eps, 1] with the moments they promise.
TEST(FlowTimes, SchedulesDrawWhatTheyDocument) {
  constexpr int64_t kN = 200000;
  FlowTimeDistribution uniform;
  uniform.eps = 0.02;
  Rng a(7), b(7);
  EXPECT_EQ(uniform.sample(64, a, DType::kFloat64).to_vector(),
            sample_flow_time(64, 0.02, b, DType::kFloat64).to_vector());

  FlowTimeDistribution logit{.kind = FlowTimeDistribution::Kind::kLogitNormal,
                             .eps = 0.01,
                             .logit_mean = -1.0,
                             .logit_std = 0.5};
  Rng rng(8);
  double sum_logit = 0, sum_sq = 0;
  for (double t : logit.sample(kN, rng, DType::kFloat64).to_vector()) {
    ASSERT_GE(t, 0.01);
    ASSERT_LE(t, 1.0);
    const double u = (t - 0.01) / 0.99, l = std::log(u / (1 - u));
    sum_logit += l;
    sum_sq += l * l;
  }
  const double mean_logit = sum_logit / kN;
  EXPECT_NEAR(mean_logit, -1.0, 0.01);
  EXPECT_NEAR(std::sqrt(sum_sq / kN - mean_logit * mean_logit), 0.5, 0.01);

  FlowTimeDistribution mixture{.kind = FlowTimeDistribution::Kind::kNearEpsMixture,
                               .eps = 0.01,
                               .near_eps_fraction = 0.3,
                               .near_eps_width = 0.05};
  int64_t near = 0;
  for (double t : mixture.sample(kN, rng, DType::kFloat64).to_vector()) {
    ASSERT_GE(t, 0.01);
    ASSERT_LE(t, 1.0);
    near += t <= 0.06;
  }
  // 0.3 from the near part plus the uniform part's own share of [eps, eps + width].
  EXPECT_NEAR(static_cast<double>(near) / kN, 0.3 + 0.7 * 0.05 / 0.99, 0.005);
}

// A clean-action network F is read as v = (F - x) / max(1 - t, clamp): exact values, its
// gradient, and the one-step estimate x + (1 - t) v, which is F itself where 1 - t >= clamp.
TEST(CleanActionPrediction, VelocityAndOneStepEstimateFollowTheFormula) {
  Fixture f;
  auto network = std::shared_ptr<const VelocityField>(&f.field, [](const VelocityField*) {});
  const CleanActionVelocity velocity(network, 0.1);
  Rng rng(9);
  const Tensor x = Tensor::randn({kB, kT, kA}, rng, DType::kFloat64);
  const Tensor t =
      Tensor::from_vector({kB}, std::span<const double>(std::vector<double>{0.01, 0.5, 0.95}));
  const std::vector<double> got = velocity.forward(x, t, f.cond).to_vector(), xs = x.to_vector(),
                            tv = t.to_vector();
  const std::vector<double> estimate = one_step_estimate(velocity, x, t, f.cond).to_vector();
  for (int64_t b = 0; b < kB; ++b) {
    const std::vector<double> out = f.field.eval(f.row(x, b, kD), tv[b], f.row(f.cond, b, kC), 0);
    const double divisor = std::max(1.0 - tv[b], 0.1);
    for (int64_t i = 0; i < kD; ++i) {
      EXPECT_NEAR(got[b * kD + i], (out[i] - xs[b * kD + i]) / divisor, 1e-12);
      // 1 - t = 0.05 < clamp at t = 0.95: the estimate stops short of F.
      const double want =
          b < 2 ? out[i] : xs[b * kD + i] + (1 - tv[b]) * (out[i] - xs[b * kD + i]) / 0.1;
      EXPECT_NEAR(estimate[b * kD + i], want, 1e-12);
    }
  }
  GradCheckResult r = gradcheck(
      [&](const std::vector<Tensor>&) { return mean(square(velocity.forward(x, t, f.cond))); },
      f.field.parameters());
  EXPECT_TRUE(r.ok) << r.log;
  // Of a velocity network, the estimate is x + (1 - t) v.
  const std::vector<double> v = f.field.forward(x, t, f.cond, Tensor()).to_vector(),
                            plain = one_step_estimate(f.field, x, t, f.cond).to_vector();
  for (int64_t b = 0; b < kB; ++b) {
    for (int64_t i = 0; i < kD; ++i) {
      EXPECT_NEAR(plain[b * kD + i], xs[b * kD + i] + (1 - tv[b]) * v[b * kD + i], 1e-12);
    }
  }
  EXPECT_EQ(prediction_target_from_string("clean_action"), PredictionTarget::kCleanAction);
  EXPECT_EQ(to_string(PredictionTarget::kVelocity), "velocity");
  EXPECT_THROW(prediction_target_from_string("x0"), UserError);
}

TEST(Objectives, ConsistencyFmMatchesReference) {
  Fixture f;
  auto o = objective("consistency_fm", {{"delta", 0.2}, {"alpha", 0.3}});
  Rng rng(8);
  const std::vector<double> x0 = normals(rng, kB * kD), t = flow_times(rng, 0.01);
  double total = 0;
  for (int64_t b = 0; b < kB; ++b) {
    const std::vector<double> x1 = f.row(f.x1, b, kD), c = f.row(f.cond, b, kC);
    const double r = std::min(t[b] + 0.2, 1.0);
    const double s = t[b] <= 0.5 ? 0.5 : 1.0;  // two segments, searchsorted left
    std::vector<double> xt(kD), xr(kD), xs(kD);
    for (int64_t i = 0; i < kD; ++i) {
      const double x0i = x0[b * kD + i];
      xt[i] = t[b] * x1[i] + (1 - t[b]) * x0i;
      xr[i] = r * x1[i] + (1 - r) * x0i;
      xs[i] = s * x1[i] + (1 - s) * x0i;
    }
    const std::vector<double> vt = f.field.eval(xt, t[b], c, 0), vr = f.field.eval(xr, r, c, 0);
    double lf = 0, lv = 0;
    for (int64_t i = 0; i < kD; ++i) {
      const double ft = xt[i] + (s - t[b]) * vt[i];
      const double fr = r < 1.0 ? xr[i] + (s - r) * vr[i] : xs[i];
      lf += std::pow(ft - fr, 2);
      lv += std::pow(vt[i] - vr[i], 2);
    }
    const double mask = (s - t[b]) > 1.01 * 0.2 ? 1.0 : 0.0;
    total += lf / kD + 0.3 * mask * lv / kD;
  }
  EXPECT_NEAR(loss_of(*o, f, 8), total / kB, 1e-12);
  expect_gradcheck(*o, f, 8);
}

// detach_r evaluates v_r = u(x_r, r) without gradient: the loss is the same, and the gradient
// is that of a loss built here with v_r detached by hand (without detach_r, of the same loss
// with v_r attached). The two gradients differ, so the r-branch does carry gradient.
TEST(Objectives, ConsistencyFmDetachRDropsTheRBranchGradient) {
  Fixture f;
  const double delta = 0.2, alpha = 0.3;
  auto hand_loss = [&](bool detach) {
    Rng rng(8);
    const std::vector<double> x0 = normals(rng, kB * kD), t = flow_times(rng, 0.01);
    std::vector<double> xt, xr, xs, tv, rv, sv, inside, mask;
    for (int64_t b = 0; b < kB; ++b) {
      const double r = std::min(t[b] + delta, 1.0), s = t[b] <= 0.5 ? 0.5 : 1.0;
      const std::vector<double> x1 = f.row(f.x1, b, kD);
      for (int64_t i = 0; i < kD; ++i) {
        const double x0i = x0[b * kD + i];
        xt.push_back(t[b] * x1[i] + (1 - t[b]) * x0i);
        xr.push_back(r * x1[i] + (1 - r) * x0i);
        xs.push_back(s * x1[i] + (1 - s) * x0i);
        tv.push_back(t[b]);
        rv.push_back(r);
        sv.push_back(s);
        inside.push_back(r < 1.0 ? 1.0 : 0.0);
        mask.push_back((s - t[b]) > 1.01 * delta ? 1.0 : 0.0);
      }
    }
    auto tensor = [](const std::vector<double>& v) {
      return Tensor::from_vector({kB, kT, kA}, std::span<const double>(v));
    };
    auto times = [&](const std::vector<double>& v) {
      std::vector<double> per_b;
      for (int64_t b = 0; b < kB; ++b) per_b.push_back(v[b * kD]);
      return Tensor::from_vector({kB}, std::span<const double>(per_b));
    };
    const Tensor v_t = f.field.forward(tensor(xt), times(tv), f.cond, Tensor());
    Tensor v_r = f.field.forward(tensor(xr), times(rv), f.cond, Tensor());
    if (detach) v_r = v_r.detach();
    const Tensor f_t = tensor(xt) + (tensor(sv) - tensor(tv)) * v_t;
    const Tensor f_r = tensor(inside) * (tensor(xr) + (tensor(sv) - tensor(rv)) * v_r) +
                       (1.0 - tensor(inside)) * tensor(xs);
    return mean(square(f_t - f_r)) + mean(tensor(mask) * square(v_t - v_r)) * alpha;
  };
  expect_detach_r_drops_the_r_gradient(
      f, 8,
      [&](bool detach) {
        return objective("consistency_fm",
                         {{"delta", delta}, {"alpha", alpha}, {"detach_r", detach}});
      },
      hand_loss);
}

TEST(Objectives, MeanFlowMatchesReferenceWithExactJvp) {
  Fixture f;
  auto o = objective("meanflow", {{"equal_fraction", 0.34}});
  EXPECT_TRUE(o->uses_second_time());
  Rng rng(21);
  std::vector<double> t(kB), r(kB);
  auto logistic = [](double z) { return 1 / (1 + std::exp(-z)); };
  for (int64_t b = 0; b < kB; ++b) {
    const double a = logistic(-0.4 + rng.normal()), c = logistic(-0.4 + rng.normal());
    t[b] = std::max(a, c);
    r[b] = std::min(a, c);
  }
  std::vector<int64_t> order(kB);
  std::iota(order.begin(), order.end(), 0);
  for (int64_t i = kB - 1; i > 0; --i) std::swap(order[i], order[rng.uniform_int(0, i + 1)]);
  r[order[0]] = t[order[0]];  // 0.34 * 3 = 1 sample with r = t
  const std::vector<double> e = normals(rng, kB * kD);
  const std::vector<double> w = f.field.parameters()[0].to_vector();
  const std::vector<double> a = f.field.parameters()[1].to_vector();
  double total = 0;
  std::vector<double> zs, ts = t, rs = r, targets, weights;
  for (int64_t b = 0; b < kB; ++b) {
    const std::vector<double> x = f.row(f.x1, b, kD), c = f.row(f.cond, b, kC);
    std::vector<double> z(kD), v(kD);
    for (int64_t i = 0; i < kD; ++i) {
      z[i] = (1 - t[b]) * x[i] + t[b] * e[b * kD + i];
      v[i] = e[b * kD + i] - x[i];
    }
    const std::vector<double> u = f.field.eval(z, t[b], c, r[b]);
    double mse = 0;
    for (int64_t i = 0; i < kD; ++i) {
      double dudt = a[i];  // exact JVP of the linear field along (v, dr = 0, dt = 1)
      for (int64_t j = 0; j < kD; ++j) dudt += w[i * kD + j] * v[j];
      const double target = v[i] - (t[b] - r[b]) * dudt;
      mse += std::pow(u[i] - target, 2);
      zs.push_back(z[i]);
      targets.push_back(target);
    }
    mse /= kD;
    weights.push_back(1 / std::sqrt(mse + 1e-3));
    total += mse * weights.back();
  }
  // The central difference is exact for a linear field up to rounding.
  EXPECT_NEAR(loss_of(*o, f, 21), total / kB, 1e-9);

  // The target and the weight are held constant, so the gradient is that of the surrogate
  // mean_b(w_b mse(u(z_b, r_b, t_b), target_b)) with w and target fixed: check both.
  auto tensor = [](const std::vector<double>& v, const Shape& shape) {
    return Tensor::from_vector(shape, std::span<const double>(v));
  };
  const Tensor z = tensor(zs, {kB, kT, kA}), target = tensor(targets, {kB, kT, kA});
  const Tensor tt = tensor(ts, {kB}), rt = tensor(rs, {kB}), wt = tensor(weights, {kB, 1, 1});
  auto surrogate = [&](const std::vector<Tensor>&) {
    return mean(mean(square(f.field.forward(z, tt, f.cond, rt) - target), {1, 2}, true) * wt);
  };
  GradCheckResult check = gradcheck(surrogate, f.field.parameters());
  EXPECT_TRUE(check.ok) << check.log;
  f.field.zero_grad();
  surrogate({}).backward();
  std::vector<std::vector<double>> expected;
  for (const Tensor& p : f.field.parameters()) expected.push_back(p.grad().to_vector());
  f.field.zero_grad();
  Rng rng2(21);
  o->loss(f.field, f.x1, f.cond, rng2, {}).total.backward();
  const std::vector<Tensor> params = f.field.parameters();
  for (size_t k = 0; k < params.size(); ++k) {
    const std::vector<double> got = params[k].grad().to_vector();
    for (size_t i = 0; i < got.size(); ++i) EXPECT_NEAR(got[i], expected[k][i], 1e-8) << k;
  }
}

// MeanFlow's du/dt on the mlp and unet1d fields (t and r each through sinusoid(99 t) -> MLP, as
// trained): float32 at the objective's default step against a float64 central difference at
// h = 1e-6 on the same weights. The float32 central difference at h = 5e-3 (the former method)
// is printed and must be clearly worse, which shows the fields do exercise the high
// frequencies.
TEST(Objectives, MeanFlowTimeDerivativeIsAccurateOnASinusoidalEmbedding) {
  const PluginComponent& meanflow = Registry::global().find("objective", "meanflow", "test");
  double step = 0;
  for (const ParamSpec& spec : meanflow.entry->params) {
    if (spec.name == "jvp_step") step = std::get<double>(spec.default_value);
  }
  ASSERT_GT(step, 0);
  PolicyShapes shapes;
  shapes.action_dim = 2;
  shapes.horizon = 8;
  shapes.second_time = true;
  shapes.time_embedding_scale = 99.0;
  const ConditionSpec cond_spec{3, 1};
  const int64_t batch = 16;
  Rng rng(3);
  const Tensor z = Tensor::randn({batch, 8, 2}, rng), e = Tensor::randn({batch, 8, 2}, rng);
  const Tensor cond = Tensor::randn({batch, 3}, rng);
  const Tensor t = Tensor::uniform({batch}, 0.05, 0.95, rng);
  const Tensor r = t * Tensor::uniform({batch}, 0.0, 1.0, rng);
  auto relative_error = [](const Tensor& got, const Tensor& want) {
    const std::vector<double> g = got.to_vector(), w = want.to_vector();
    double num = 0, den = 0;
    for (size_t i = 0; i < g.size(); ++i) {
      num += (g[i] - w[i]) * (g[i] - w[i]);
      den += w[i] * w[i];
    }
    return std::sqrt(num / den);
  };
  // v = e - z (any tangent), and v = 0 (the time direction alone, where the embedding acts).
  const std::vector<std::pair<std::string, Tensor>> tangents = {
      {"v = e - z", e - z}, {"v = 0", Tensor::zeros({batch, 8, 2})}};
  const std::vector<std::pair<std::string, std::map<std::string, ParamValue>>> fields = {
      {"mlp", {{"hidden_dims", std::vector<int64_t>{64, 64}}}},
      {"unet1d", {{"down_dims", std::vector<int64_t>{16, 32}}}}};
  for (const auto& field_entry : fields) {
    // Named copies, not structured bindings: lambdas capture bindings only from C++20 compilers
    // newer than the sanitizer suite's clang 14.
    const std::string& field_name = field_entry.first;
    const std::map<std::string, ParamValue>& field_params = field_entry.second;
    auto make_field = [&] {
      auto field = Registry::global().create<VelocityField>(field_name, field_params, "test");
      Rng init(7);
      field->build(shapes, cond_spec, init);
      return field;
    };
    auto field32 = make_field(), field64 = make_field();
    field64->to(DType::kFloat64);
    for (const auto& tangent : tangents) {
      const std::string& name = tangent.first;
      const Tensor& v = tangent.second;
      auto u64 = [&](double s) {
        return field64->forward(z.to(DType::kFloat64) + v.to(DType::kFloat64) * s,
                                t.to(DType::kFloat64) + s, cond.to(DType::kFloat64),
                                r.to(DType::kFloat64));
      };
      const double h = 1e-6;
      const Tensor reference = (u64(h) - u64(-h)) * (1.0 / (2 * h));
      const Tensor got = mean_flow_time_derivative(*field32, z, r, t, cond, v, step);
      EXPECT_EQ(got.dtype(), DType::kFloat32);
      const double h_old = 5e-3;
      const Tensor old = (field32->forward(z + v * h_old, t + h_old, cond, r) -
                          field32->forward(z - v * h_old, t - h_old, cond, r)) *
                         (1.0 / (2 * h_old));
      const double error = relative_error(got, reference);
      const double old_error = relative_error(old, reference);
      std::printf("%s du/dt, %s: relative error %.2e (step %g), central difference 5e-3: %.2e\n",
                  field_name.c_str(), name.c_str(), error, step, old_error);
      EXPECT_LT(error, 1e-3) << field_name << ", " << name;
      EXPECT_GT(old_error, 10 * error) << field_name << ", " << name;
    }
  }
}

TEST(Objectives, DdpmMatchesReference) {
  Fixture f;
  auto o = objective("ddpm");
  EXPECT_EQ(o->time_embedding_scale(), 1.0);
  std::vector<double> abar;
  double prod = 1;
  auto alpha_bar = [](double s) { return std::pow(std::cos((s + 0.008) / 1.008 * M_PI / 2), 2); };
  for (int i = 0; i < 100; ++i) {
    prod *= 1 - std::min(1 - alpha_bar((i + 1) / 100.0) / alpha_bar(i / 100.0), 0.999);
    abar.push_back(prod);
  }
  Rng rng(13);
  std::vector<int64_t> k(kB);
  for (int64_t& s : k) s = rng.uniform_int(0, 100);
  const std::vector<double> noise = normals(rng, kB * kD);
  double sum = 0;
  for (int64_t b = 0; b < kB; ++b) {
    const std::vector<double> x1 = f.row(f.x1, b, kD), c = f.row(f.cond, b, kC);
    std::vector<double> xk(kD);
    for (int64_t i = 0; i < kD; ++i) {
      xk[i] = std::sqrt(abar[k[b]]) * x1[i] + std::sqrt(1 - abar[k[b]]) * noise[b * kD + i];
    }
    const std::vector<double> eps = f.field.eval(xk, static_cast<double>(k[b]), c, 0);
    for (int64_t i = 0; i < kD; ++i) sum += std::pow(eps[i] - noise[b * kD + i], 2);
  }
  EXPECT_NEAR(loss_of(*o, f, 13), sum / (kB * kD), 1e-12);
  expect_gradcheck(*o, f, 13);
}

// A field whose flow from any x0 ends exactly at x0 + v: Euler with any NFE lands there.
TEST(Samplers, EulerIntegratesAConstantFieldExactly) {
  Fixture f;
  for (Tensor p : f.field.parameters()) p.fill_(0.0);
  auto euler = sampler("euler");
  // u = C c is constant in x and t, so N steps of 1/N move x0 by exactly u.
  f.field.parameters()[3].fill_(0.25);
  Rng rng(1);
  const Tensor x0 = Tensor::zeros({kB, kT, kA}, DType::kFloat64);
  for (int nfe : {1, 3, 10}) {
    SampleTrace trace;
    const Tensor x = euler->sample(f.field, f.cond, x0, nfe, rng, &trace);
    EXPECT_EQ(trace.outputs.size(), static_cast<size_t>(nfe));
    const std::vector<double> c = f.cond.to_vector(), got = x.to_vector();
    for (int64_t b = 0; b < kB; ++b) {
      const double expected = 0.25 * (c[b * kC] + c[b * kC + 1] + c[b * kC + 2]);
      for (int64_t i = 0; i < kD; ++i) EXPECT_NEAR(got[b * kD + i], expected, 1e-12);
    }
  }
}

TEST(Samplers, MeanFlowOneStepIsZMinusU) {
  Fixture f;
  auto meanflow = sampler("meanflow");
  Rng rng(2);
  const Tensor z = Tensor::randn({kB, kT, kA}, rng, DType::kFloat64);
  const Tensor x = meanflow->sample(f.field, f.cond, z, 1, rng);
  const Tensor expected = z - f.field.forward(z, Tensor::ones({kB}, DType::kFloat64), f.cond,
                                              Tensor::zeros({kB}, DType::kFloat64));
  const std::vector<double> a = x.to_vector(), b = expected.to_vector();
  for (size_t i = 0; i < a.size(); ++i) EXPECT_NEAR(a[i], b[i], 1e-12);
}

TEST(Samplers, DdpmAndDdimCheckTheirStepCounts) {
  Fixture f;
  Rng rng(3);
  const Tensor x0 = Tensor::randn({kB, kT, kA}, rng, DType::kFloat64);
  auto ddpm = sampler("ddpm");
  EXPECT_THROW(ddpm->sample(f.field, f.cond, x0, 5, rng), UserError);
  SampleTrace trace;
  const Tensor x = ddpm->sample(f.field, f.cond, x0, 100, rng, &trace);
  EXPECT_EQ(trace.outputs.size(), 100u);
  for (double v : x.to_vector()) EXPECT_TRUE(std::isfinite(v));
  auto ddim = sampler("ddim");
  SampleTrace ddim_trace;
  ddim->sample(f.field, f.cond, x0, 5, rng, &ddim_trace);
  EXPECT_EQ(ddim_trace.outputs.size(), 5u);
  EXPECT_THROW(ddim->sample(f.field, f.cond, x0, 101, rng), UserError);
}

}  // namespace
}  // namespace efflow
