// AdamW against PyTorch (tests/golden/nn/adamw.h5 from tests/golden/make_nn_fixtures.py), the
// cosine warm-up schedule, Diffusion Policy's EMA decay and global-norm clipping.
#include <gtest/gtest.h>

#include <cmath>

#include "efflow/data/checkpoint_file.h"
#include "efflow/nn/adamw.h"
#include "efflow/nn/ema.h"
#include "efflow/nn/grad_clip.h"
#include "efflow/nn/linear.h"
#include "efflow/nn/schedule.h"

namespace efflow::nn {
namespace {

const std::string kFixture = std::string(EFFLOW_TEST_DATA_DIR) + "/golden/nn/adamw.h5";

double max_rel_error(const Tensor& actual, const Tensor& expected) {
  std::vector<double> a = actual.to_vector(), e = expected.to_vector();
  EXPECT_EQ(a.size(), e.size());
  double err = 0, scale = 0;
  for (size_t i = 0; i < a.size(); ++i) {
    err = std::max(err, std::abs(a[i] - e[i]));
    scale = std::max(scale, std::abs(e[i]));
  }
  return err / std::max(scale, 1e-30);
}

class AdamWGolden : public ::testing::TestWithParam<DType> {};

TEST_P(AdamWGolden, ThreeStepsMatchPyTorch) {
  const DType dtype = GetParam();
  Archive golden = load_archive(kFixture);
  Rng rng(0);
  Linear lin(5, 3, rng);
  lin.to(dtype);
  for (auto& [name, p] : lin.named_parameters()) p.copy_(golden.get("initial/" + name).to(dtype));
  AdamWOptions options;
  options.lr = golden.double_attribute("lr");
  options.beta1 = golden.double_attribute("beta1");
  options.beta2 = golden.double_attribute("beta2");
  options.eps = golden.double_attribute("eps");
  options.weight_decay = golden.double_attribute("weight_decay");
  AdamW adamw(lin.named_parameters(), options);
  const int64_t steps = golden.int_attribute("steps");
  ASSERT_EQ(steps, 3);
  const double tolerance = dtype == DType::kFloat64 ? 1e-12 : 1e-5;
  for (int64_t s = 1; s <= steps; ++s) {
    const std::string prefix = "step" + std::to_string(s) + "/";
    for (auto& [name, p] : lin.named_parameters())
      p.set_grad(golden.get(prefix + "grads/" + name).to(dtype));
    adamw.step();
    for (auto& [name, p] : lin.named_parameters())
      EXPECT_LE(max_rel_error(p, golden.get(prefix + "params/" + name)), tolerance)
          << name << " after step " << s;
  }
  for (const auto& st : adamw.state()) {
    EXPECT_EQ(st.step, 3);
    EXPECT_EQ(golden.get("final_state/step/" + st.name).item(), 3.0);
    EXPECT_LE(max_rel_error(st.exp_avg, golden.get("final_state/exp_avg/" + st.name)), tolerance);
    EXPECT_LE(max_rel_error(st.exp_avg_sq, golden.get("final_state/exp_avg_sq/" + st.name)),
              tolerance);
  }
}

INSTANTIATE_TEST_SUITE_P(Dtypes, AdamWGolden, ::testing::Values(DType::kFloat32, DType::kFloat64));

TEST(AdamW, ParametersWithoutGradientAreSkipped) {
  Tensor a = Tensor::ones({2}).set_requires_grad();
  Tensor b = Tensor::ones({2}).set_requires_grad();
  AdamW adamw(std::vector<Tensor>{a, b}, AdamWOptions{.lr = 0.1, .weight_decay = 0.5});
  a.set_grad(Tensor::ones({2}));
  adamw.step();
  EXPECT_EQ(b.to_vector(), (std::vector<double>{1, 1}));  // no decay either
  EXPECT_EQ(adamw.state()[1].step, 0);
  EXPECT_EQ(adamw.state()[0].step, 1);
  // First step: m_hat = g, v_hat = g^2, so the update is lr * g / (|g| + eps) after decay.
  EXPECT_NEAR(a.to_vector()[0], 1.0 * (1 - 0.1 * 0.5) - 0.1 / (1 + 1e-8), 1e-6);
}

TEST(AdamW, BadOptionsAreUserErrors) {
  Tensor a = Tensor::ones({2}).set_requires_grad();
  EXPECT_THROW(AdamW(std::vector<Tensor>{a}, AdamWOptions{.beta1 = 1.0}), UserError);
  EXPECT_THROW(AdamW(std::vector<Tensor>{a}, AdamWOptions{.lr = -1}), UserError);
}

TEST(CosineWarmupSchedule, MatchesDiffusersFormula) {
  CosineWarmupSchedule s{.warmup_steps = 10, .total_steps = 110};
  EXPECT_DOUBLE_EQ(s.multiplier(0), 0.0);
  EXPECT_DOUBLE_EQ(s.multiplier(5), 0.5);
  EXPECT_DOUBLE_EQ(s.multiplier(10), 1.0);
  EXPECT_NEAR(s.multiplier(35), 0.5 * (1 + std::cos(M_PI * 0.25)), 1e-15);
  EXPECT_NEAR(s.multiplier(60), 0.5, 1e-15);
  EXPECT_NEAR(s.multiplier(110), 0.0, 1e-15);
  CosineWarmupSchedule no_warmup{.warmup_steps = 0, .total_steps = 100};
  EXPECT_DOUBLE_EQ(no_warmup.multiplier(0), 1.0);
}

TEST(EmaModel, DecayFollowsDiffusionPolicy) {
  Rng rng(1);
  auto model = std::make_shared<Linear>(2, 2, rng);
  auto averaged = std::make_shared<Linear>(2, 2, rng);
  EmaModel ema(averaged, *model);
  EXPECT_EQ(ema.decay_at(0), 0.0);
  EXPECT_EQ(ema.decay_at(1), 0.0);
  EXPECT_NEAR(ema.decay_at(2), 1.0 - std::pow(2.0, -0.75), 1e-15);
  EXPECT_NEAR(ema.decay_at(11), 1.0 - std::pow(11.0, -0.75), 1e-15);
  EXPECT_EQ(ema.decay_at(100000000), 0.9999);
  EmaModel delayed(std::make_shared<Linear>(2, 2, rng), *model, EmaOptions{.update_after_step = 5});
  EXPECT_EQ(delayed.decay_at(6), 0.0);
  EXPECT_NEAR(delayed.decay_at(7), 1.0 - std::pow(2.0, -0.75), 1e-15);
}

TEST(EmaModel, UpdatesAverageTheWeights) {
  Rng rng(2);
  auto model = std::make_shared<Linear>(2, 2, rng);
  auto averaged = std::make_shared<Linear>(2, 2, rng);
  EmaModel ema(averaged, *model);
  EXPECT_EQ(averaged->weight().to_vector(), model->weight().to_vector());  // starts as a copy
  Tensor w = model->weight();
  w.fill_(1.0);
  ema.update(*model);  // decay 0
  w.fill_(2.0);
  ema.update(*model);  // decay 0
  EXPECT_EQ(averaged->weight().to_vector()[0], 2.0);
  w.fill_(4.0);
  ema.update(*model);  // decay 1 - 2^-0.75
  const double d = 1.0 - std::pow(2.0, -0.75);
  EXPECT_NEAR(averaged->weight().to_vector()[3], d * 2.0 + (1 - d) * 4.0, 1e-6);
  EXPECT_EQ(ema.optimization_step(), 3);
  EXPECT_FALSE(averaged->is_training());
}

TEST(GradClip, ScalesToMaxNormAndReturnsTheNormBefore) {
  Tensor a = Tensor::zeros({2}).set_requires_grad();
  Tensor b = Tensor::zeros({1}).set_requires_grad();
  Tensor c = Tensor::zeros({1}).set_requires_grad();  // no gradient: ignored
  a.set_grad(Tensor::from_vector({2}, {3.0, 0.0}));
  b.set_grad(Tensor::from_vector({1}, {4.0}));
  EXPECT_NEAR(clip_grad_norm({a, b, c}, 10.0), 5.0, 1e-12);
  EXPECT_EQ(a.grad().to_vector()[0], 3.0);  // under the limit: unchanged
  EXPECT_NEAR(clip_grad_norm({a, b, c}, 1.0), 5.0, 1e-12);
  EXPECT_NEAR(a.grad().to_vector()[0], 3.0 / (5.0 + 1e-6), 1e-7);
  EXPECT_NEAR(grad_norm({a, b}), 1.0, 1e-6);
}

}  // namespace
}  // namespace efflow::nn
