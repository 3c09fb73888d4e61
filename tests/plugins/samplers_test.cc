// Samplers (euler, ddpm, ddim, meanflow): each sample against a recursion written here from the
// published formulas, with fields whose output is known in closed form; the times each field
// evaluation receives; the DDIM timestep tables; the noise schedule; and the SampleTrace
// contract of sampler.h.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <numbers>

#include "efflow/policy/noise_schedule.h"
#include "efflow/policy/sampler.h"
#include "efflow/registry/registry.h"
#include "efflow/tensor/ops.h"

namespace efflow {
namespace {

using Given = std::map<std::string, ParamValue>;

constexpr int64_t kB = 2, kT = 3, kA = 2;

// u = a x + b t (+ c r when r is given), elementwise, whatever the dtype; records the times of
// every evaluation (and checks they are one value per batch).
class ProbeField : public VelocityField {
 public:
  ProbeField(double a, double b, double c = 0.0) : a_(a), b_(b), c_(c) {}
  std::string type_name() const override { return "ProbeField"; }
  void build(const PolicyShapes&, const ConditionSpec&, Rng&) override {}
  bool accepts_second_time() const override { return true; }
  Tensor forward(const Tensor& x, const Tensor& t, const Tensor&, const Tensor& r) const override {
    ts.push_back(single_value(t, x.size(0)));
    Tensor u = x * a_ + reshape(t, {x.size(0), 1, 1}) * b_;
    if (r.defined()) {
      rs.push_back(single_value(r, x.size(0)));
      u = u + reshape(r, {x.size(0), 1, 1}) * c_;
    }
    return u;
  }
  double eval(double x, double t, double r = 0.0) const { return a_ * x + b_ * t + c_ * r; }

  mutable std::vector<double> ts, rs;

 private:
  static double single_value(const Tensor& t, int64_t batch) {
    const std::vector<double> v = t.to_vector();
    EXPECT_EQ(static_cast<int64_t>(v.size()), batch);
    for (double x : v) EXPECT_EQ(x, v[0]);
    return v[0];
  }
  double a_, b_, c_;
};

std::shared_ptr<Sampler> sampler(const std::string& name, const Given& params = {}) {
  return Registry::global().create<Sampler>(name, params, "test." + name);
}

Tensor prior(uint64_t seed, double scale = 1.0) {
  Rng rng(seed);
  return Tensor::randn({kB, kT, kA}, rng, DType::kFloat64) * scale;
}

void expect_values_near(const std::vector<double>& got, const std::vector<double>& want,
                        double rel_tol, const std::string& what) {
  ASSERT_EQ(got.size(), want.size()) << what;
  for (size_t i = 0; i < got.size(); ++i) {
    EXPECT_NEAR(got[i], want[i], rel_tol * std::max(1.0, std::abs(want[i])))
        << what << " [" << i << "]";
  }
}

// The cosine schedule's abar_k written from Nichol & Dhariwal's closed form:
// abar(t) = f(t)/f(0) with f(t) = cos((t + 0.008)/1.008 pi/2)^2 and each beta capped at 0.999.
struct CosineReference {
  std::vector<double> betas, abar;
  explicit CosineReference(int steps) {
    auto f = [](double t) {
      return std::pow(std::cos((t + 0.008) / 1.008 * std::numbers::pi / 2), 2);
    };
    double prod = 1;
    for (int k = 0; k < steps; ++k) {
      const double beta =
          std::min(1 - f((k + 1.0) / steps) / f(static_cast<double>(k) / steps), 0.999);
      betas.push_back(beta);
      prod *= 1 - beta;
      abar.push_back(prod);
    }
  }
};

TEST(NoiseSchedule, CosineBetasMatchTheClosedForm) {
  for (int steps : {7, 100}) {
    const NoiseSchedule s = NoiseSchedule::make("squaredcos_cap_v2", steps, 1e-4, 0.02, "test");
    const CosineReference ref(steps);
    expect_values_near(s.betas, ref.betas, 1e-13, "betas");
    expect_values_near(s.alphas_cumprod, ref.abar, 1e-13, "alphas_cumprod");
    EXPECT_EQ(s.betas.back(), 0.999);  // f(1) = 0: the last beta is the cap
  }
  const NoiseSchedule lin = NoiseSchedule::make("linear", 5, 0.1, 0.5, "test");
  expect_values_near(lin.betas, {0.1, 0.2, 0.3, 0.4, 0.5}, 1e-15, "linear betas");
  EXPECT_THROW(NoiseSchedule::make("cosine", 5, 0.1, 0.5, "test"), UserError);
}

// Euler with u = a x + b t: the grid t_i = i/N (1 - eps) + eps exactly as the field receives it,
// and x_{i+1} = x_i + (a x_i + b t_i) / N.
TEST(Samplers, EulerFollowsItsTimeGridOnATimeDependentField) {
  for (double eps : {0.01, 0.25}) {
    auto euler = sampler("euler", {{"eps", eps}});
    for (int n : {1, 3, 5}) {
      ProbeField field(0.7, -1.3);
      const Tensor x0 = prior(1);
      Rng rng(0);
      const std::vector<double> got = euler->sample(field, Tensor(), x0, n, rng).to_vector();
      std::vector<double> grid, want = x0.to_vector();
      for (int i = 0; i < n; ++i) grid.push_back(eps + (1 - eps) * i / n);
      ASSERT_EQ(field.ts.size(), grid.size());
      for (int i = 0; i < n; ++i)
        EXPECT_DOUBLE_EQ(field.ts[i], grid[i]) << "eps " << eps << " i " << i;
      EXPECT_TRUE(field.rs.empty());
      for (double& x : want) {
        for (int i = 0; i < n; ++i) x += (0.7 * x - 1.3 * grid[i]) / n;
      }
      expect_values_near(got, want, 1e-13, "euler nfe " + std::to_string(n));
    }
  }
}

// MeanFlow with u = a z + b t + c r: the field is asked for (r, t) = (t_{i+1}, t_i) with
// t_i = 1 - i/N, and z_{i+1} = z_i - (t_i - t_{i+1}) u(z_i, t_{i+1}, t_i).
TEST(Samplers, MeanFlowMultiStepFollowsTheHandRecursion) {
  auto meanflow = sampler("meanflow");
  for (int n : {1, 2, 3}) {
    ProbeField field(0.4, 0.9, -0.6);
    const Tensor z0 = prior(2);
    Rng rng(0);
    const std::vector<double> got = meanflow->sample(field, Tensor(), z0, n, rng).to_vector();
    std::vector<double> t(n + 1);
    for (int i = 0; i <= n; ++i) t[i] = static_cast<double>(n - i) / n;  // 1 - i/N
    ASSERT_EQ(field.ts.size(), static_cast<size_t>(n));
    ASSERT_EQ(field.rs.size(), static_cast<size_t>(n));
    for (int i = 0; i < n; ++i) {
      EXPECT_DOUBLE_EQ(field.ts[i], t[i]) << "t, step " << i;
      EXPECT_DOUBLE_EQ(field.rs[i], t[i + 1]) << "r, step " << i;
    }
    std::vector<double> want = z0.to_vector();
    for (double& z : want) {
      for (int i = 0; i < n; ++i) z -= (t[i] - t[i + 1]) * field.eval(z, t[i], t[i + 1]);
    }
    expect_values_near(got, want, 1e-13, "meanflow nfe " + std::to_string(n));
  }
}

// The DDPM chain with a known epsilon (a x + b k), replaying its noise draws: the posterior mean
// coef_x0 x0_hat + coef_xt x_t with
//   coef_x0 = sqrt(abar_prev) beta_t / (1 - abar_t), coef_xt = sqrt(alpha_t) (1 - abar_prev) /
//   (1 - abar_t), x0_hat = clip((x_t - sqrt(1 - abar_t) eps) / sqrt(abar_t)),
// plus sqrt(beta_t (1 - abar_prev)/(1 - abar_t)) (floored at 1e-20) times N(0, I) for k > 0.
std::vector<double> ddpm_reference(const std::vector<double>& x0, int steps, bool clip, double a,
                                   double b, uint64_t seed) {
  const CosineReference s(steps);
  Rng rng(seed);
  std::vector<double> x = x0;
  for (int k = steps - 1; k >= 0; --k) {
    const double abar = s.abar[k], abar_prev = k > 0 ? s.abar[k - 1] : 1.0;
    const double beta = s.betas[k], alpha = 1 - beta;
    std::vector<double> noise(x.size());
    if (k > 0) {
      for (double& z : noise) z = rng.normal();
    }
    for (size_t i = 0; i < x.size(); ++i) {
      const double eps = a * x[i] + b * k;
      double x0_hat = (x[i] - std::sqrt(1 - abar) * eps) / std::sqrt(abar);
      if (clip) x0_hat = std::clamp(x0_hat, -1.0, 1.0);
      const double mean = std::sqrt(abar_prev) * beta / (1 - abar) * x0_hat +
                          std::sqrt(alpha) * (1 - abar_prev) / (1 - abar) * x[i];
      const double variance = std::max(beta * (1 - abar_prev) / (1 - abar), 1e-20);
      x[i] = mean + (k > 0 ? std::sqrt(variance) * noise[i] : 0.0);
    }
  }
  return x;
}

TEST(Samplers, DdpmChainMatchesThePosteriorRecursion) {
  for (bool clip : {true, false}) {
    for (int steps : {10, 100}) {
      auto ddpm = sampler("ddpm", {{"num_train_steps", int64_t{steps}}, {"clip_sample", clip}});
      ProbeField field(0.3, 0.01);
      const Tensor x0 = prior(3, 2.0);
      Rng rng(17);
      const std::vector<double> got = ddpm->sample(field, Tensor(), x0, steps, rng).to_vector();
      ASSERT_EQ(field.ts.size(), static_cast<size_t>(steps));
      for (int i = 0; i < steps; ++i) EXPECT_EQ(field.ts[i], steps - 1 - i);
      const std::string what = "ddpm K " + std::to_string(steps) + (clip ? " clip" : " no clip");
      expect_values_near(got, ddpm_reference(x0.to_vector(), steps, clip, 0.3, 0.01, 17), 1e-9,
                         what);
    }
  }
}

// Tables from diffusers' formulas worked by hand. trailing: round_half_even(arange(K, 0, -K/nfe))
// - 1; leading: arange(nfe) * (K // nfe), reversed.
TEST(Samplers, DdimTimestepTables) {
  using V = std::vector<int>;
  const auto trailing = DdimSpacing::kTrailing, leading = DdimSpacing::kLeading;
  EXPECT_EQ(ddim_timesteps(100, 1, trailing), V({99}));
  EXPECT_EQ(ddim_timesteps(100, 2, trailing), V({99, 49}));
  EXPECT_EQ(ddim_timesteps(100, 3, trailing), V({99, 66, 32}));
  EXPECT_EQ(ddim_timesteps(100, 5, trailing), V({99, 79, 59, 39, 19}));
  // 87.5, 62.5, 37.5 and 12.5 are exact halves: numpy rounds them to even.
  EXPECT_EQ(ddim_timesteps(100, 8, trailing), V({99, 87, 74, 61, 49, 37, 24, 11}));
  EXPECT_EQ(ddim_timesteps(10, 4, trailing), V({9, 7, 4, 1}));  // 10, 7.5, 5, 2.5
  EXPECT_EQ(ddim_timesteps(100, 1, leading), V({0}));
  EXPECT_EQ(ddim_timesteps(100, 2, leading), V({50, 0}));
  EXPECT_EQ(ddim_timesteps(100, 3, leading), V({66, 33, 0}));
  EXPECT_EQ(ddim_timesteps(100, 8, leading), V({84, 72, 60, 48, 36, 24, 12, 0}));
  // Every trailing table of K = 100 against exact rational arithmetic: K (nfe - i) / nfe rounded
  // to nearest (ties are covered by the tables above, where float and rational agree).
  for (int nfe = 1; nfe <= 100; ++nfe) {
    const V got = ddim_timesteps(100, nfe, trailing);
    ASSERT_EQ(got.size(), static_cast<size_t>(nfe));
    for (int i = 0; i < nfe; ++i) {
      const int num = 100 * (nfe - i), q = num / nfe, rem = num % nfe;
      if (2 * rem == nfe) continue;
      EXPECT_EQ(got[i], (2 * rem > nfe ? q + 1 : q) - 1) << "nfe " << nfe << " i " << i;
    }
    EXPECT_EQ(got.front(), 99);
    EXPECT_TRUE(std::is_sorted(got.rbegin(), got.rend()) &&
                std::adjacent_find(got.begin(), got.end()) == got.end());
  }
}

// DDIM (eta = 0) with a known epsilon, by hand: at each listed timestep k, with the next listed
// timestep k' (none after the last: abar' = 1),
//   x0_hat = clip((x - sqrt(1 - abar_k) eps) / sqrt(abar_k)),  x <- sqrt(abar') x0_hat +
//   sqrt(1 - abar') eps.
TEST(Samplers, DdimStepsMatchTheHandFormula) {
  const CosineReference s(100);
  struct Case {
    std::string spacing;
    int nfe;
    std::vector<int> timesteps;
  };
  for (const Case& c :
       {Case{"trailing", 1, {99}}, Case{"trailing", 3, {99, 66, 32}}, Case{"leading", 2, {50, 0}},
        Case{"trailing", 7, {99, 85, 70, 56, 42, 28, 13}}}) {
    auto ddim = sampler("ddim", {{"timestep_spacing", c.spacing}});
    ProbeField field(0.3, 0.004);
    const Tensor x0 = prior(4, 1.5);
    Rng rng(0);
    const std::vector<double> got = ddim->sample(field, Tensor(), x0, c.nfe, rng).to_vector();
    const std::string what = c.spacing + " nfe " + std::to_string(c.nfe);
    ASSERT_EQ(field.ts.size(), c.timesteps.size()) << what;
    for (size_t i = 0; i < c.timesteps.size(); ++i) EXPECT_EQ(field.ts[i], c.timesteps[i]) << what;
    std::vector<double> want = x0.to_vector();
    for (double& x : want) {
      for (size_t i = 0; i < c.timesteps.size(); ++i) {
        const int k = c.timesteps[i];
        const double abar = s.abar[k];
        const double abar_next = i + 1 < c.timesteps.size() ? s.abar[c.timesteps[i + 1]] : 1.0;
        const double eps = field.eval(x, k);
        const double x0_hat =
            std::clamp((x - std::sqrt(1 - abar) * eps) / std::sqrt(abar), -1.0, 1.0);
        x = std::sqrt(abar_next) * x0_hat + std::sqrt(1 - abar_next) * eps;
      }
    }
    expect_values_near(got, want, 1e-12, what);
  }
}

TEST(Samplers, DdimRejectsAnUnknownSpacing) {
  try {
    sampler("ddim", {{"timestep_spacing", std::string("trialing")}});
    FAIL() << "expected a UserError";
  } catch (const UserError& e) {
    EXPECT_NE(std::string(e.what()).find(
                  "timestep_spacing: expected one of 'trailing', 'leading', got 'trialing'"),
              std::string::npos)
        << e.what();
  }
}

// SampleTrace (sampler.h): nfe + 1 times in [0, 1] ending at 1, nfe + 1 states (the inputs, then
// the returned sample), nfe raw outputs (here a x + b t of the recorded input and time).
TEST(Samplers, EverySamplerKeepsTheTraceContract) {
  struct Case {
    std::string name;
    Given params;
    int nfe;
    std::vector<double> times;
  };
  const double eps = 0.01;
  std::vector<Case> cases = {
      {"euler", {}, 4, {eps, eps + (1 - eps) / 4, eps + (1 - eps) / 2, eps + 3 * (1 - eps) / 4, 1}},
      {"meanflow", {}, 4, {0, 0.25, 0.5, 0.75, 1}},
      {"ddim", {}, 2, {0, 0.5, 1}},  // timesteps 99, 49
      {"ddim", {{"timestep_spacing", std::string("leading")}}, 2, {0.49, 0.99, 1}},  // 50, 0
      {"ddim", {}, 3, {0, 1 - 67 / 100.0, 1 - 33 / 100.0, 1}},                       // 99, 66, 32
  };
  Case ddpm{"ddpm", {{"num_train_steps", int64_t{10}}}, 10, {}};
  for (int i = 0; i <= 10; ++i) ddpm.times.push_back(i / 10.0);
  cases.push_back(ddpm);
  for (const Case& c : cases) {
    const std::string what = c.name + " nfe " + std::to_string(c.nfe);
    ProbeField field(0.5, 0.02, 0.1);
    const Tensor x0 = prior(5);
    Rng rng(9);
    SampleTrace trace;
    const Tensor x = sampler(c.name, c.params)->sample(field, Tensor(), x0, c.nfe, rng, &trace);
    ASSERT_EQ(trace.times.size(), static_cast<size_t>(c.nfe + 1)) << what;
    ASSERT_EQ(trace.states.size(), static_cast<size_t>(c.nfe + 1)) << what;
    ASSERT_EQ(trace.outputs.size(), static_cast<size_t>(c.nfe)) << what;
    expect_values_near(trace.times, c.times, 1e-12, what + " times");
    EXPECT_EQ(trace.states.front().to_vector(), x0.to_vector()) << what;
    EXPECT_EQ(trace.states.back().to_vector(), x.to_vector()) << what;
    for (int i = 0; i < c.nfe; ++i) {
      std::vector<double> want = trace.states[i].to_vector();
      const double r = field.rs.empty() ? 0.0 : field.rs[i];
      for (double& v : want) v = field.eval(v, field.ts[i], r);
      expect_values_near(trace.outputs[i].to_vector(), want, 1e-14, what + " output");
    }
  }
}

}  // namespace
}  // namespace efflow
