// Objectives and samplers: on tiny fixed inputs and a fixed linear field, each loss equals a
// reference computed here independently with scalar loops (replaying the objective's random
// draws from the same seed), and each loss's gradient passes the gradient check.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <numbers>
#include <numeric>

#include "efflow/policy/objective.h"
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
  return o.loss(f.field, f.x1, f.cond, rng).total.item();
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
        return o.loss(f.field, f.x1, f.cond, rng).total;
      },
      f.field.parameters());
  EXPECT_TRUE(r.ok) << r.log;
  EXPECT_GT(r.checked, 0);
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
  o->loss(f.field, f.x1, f.cond, rng2).total.backward();
  const std::vector<Tensor> params = f.field.parameters();
  for (size_t k = 0; k < params.size(); ++k) {
    const std::vector<double> got = params[k].grad().to_vector();
    for (size_t i = 0; i < got.size(); ++i) EXPECT_NEAR(got[i], expected[k][i], 1e-8) << k;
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
