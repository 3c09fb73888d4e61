#include "efflow/nn/init.h"

#include <gtest/gtest.h>

#include <cmath>

#include "efflow/nn/conv.h"
#include "efflow/nn/linear.h"
#include "efflow/nn/normalization.h"

namespace efflow::nn {
namespace {

void expect_uniform(const Tensor& t, double bound) {
  std::vector<double> v = t.to_vector();
  double mean = 0, sq = 0, max_abs = 0;
  for (double x : v) {
    mean += x;
    sq += x * x;
    max_abs = std::max(max_abs, std::abs(x));
  }
  mean /= v.size();
  sq /= v.size();
  EXPECT_LE(max_abs, bound);
  EXPECT_GT(max_abs, 0.95 * bound);
  EXPECT_NEAR(mean, 0.0, 0.05 * bound);
  EXPECT_NEAR(sq, bound * bound / 3.0, 0.05 * bound * bound);  // variance of U(-b, b)
}

TEST(Init, FanInMatchesPyTorch) {
  EXPECT_EQ(fan_in({8, 4}), 4);
  EXPECT_EQ(fan_in({8, 4, 5}), 20);     // Conv1d [out, in, k]
  EXPECT_EQ(fan_in({8, 2, 3, 3}), 18);  // Conv2d
}

TEST(Init, LinearAndConvUseOneOverSqrtFanIn) {
  Rng rng(11);
  Linear linear(256, 128, rng);
  expect_uniform(linear.weight(), 1.0 / std::sqrt(256.0));
  expect_uniform(linear.bias(), 1.0 / std::sqrt(256.0));
  Conv1d conv(32, 64, 5, rng);
  expect_uniform(conv.weight(), 1.0 / std::sqrt(160.0));
  // Transposed: weight [in, out, k], fan_in = out * k as PyTorch computes it.
  ConvTranspose1d up(64, 64, 4, rng);
  EXPECT_EQ(up.weight().shape(), (Shape{64, 64, 4}));
  expect_uniform(up.weight(), 1.0 / std::sqrt(256.0));
  expect_uniform(up.bias(), 1.0 / std::sqrt(256.0));
}

TEST(Init, SameSeedSameWeights) {
  Rng a(5), b(5);
  EXPECT_EQ(Linear(10, 10, a).weight().to_vector(), Linear(10, 10, b).weight().to_vector());
}

TEST(Init, GroupNormStartsAsIdentityAffine) {
  GroupNorm norm(8, 64);
  for (double w : norm.weight().to_vector()) EXPECT_EQ(w, 1.0);
  for (double b : norm.bias().to_vector()) EXPECT_EQ(b, 0.0);
}

}  // namespace
}  // namespace efflow::nn
