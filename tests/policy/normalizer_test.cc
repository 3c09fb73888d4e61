// Normalizer (core/policy/normalizer.h): normalize and unnormalize invert each other for every
// kind of plan, the fitted ranges are the documented ones, and normalising commutes with
// rotations about z because each planar pair shares one symmetric range.
#include "efflow/policy/normalizer.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>

#include "efflow/tensor/ops.h"

namespace efflow {
namespace {

constexpr int64_t kRows = 200, kDim = 10;

// Training data [kRows, kDim] whose features have different offsets and spreads, x and y of the
// position deliberately unlike each other (x in [-3, 1], y in [-0.5, 2]); feature 9 is constant.
Tensor training_data(Rng& rng) {
  const double low[kDim] = {-3.0, -0.5, 0.2, -1, -1, -1, -1, -1, -1, 0.7};
  const double high[kDim] = {1.0, 2.0, 0.9, 1, 1, 1, 1, 1, 1, 0.7};
  std::vector<double> v;
  for (int64_t r = 0; r < kRows; ++r) {
    for (int64_t j = 0; j < kDim; ++j) v.push_back(low[j] + (high[j] - low[j]) * rng.uniform());
  }
  return Tensor::from_vector({kRows, kDim}, std::span<const double>(v));
}

struct NamedPlan {
  const char* name;
  NormalizationPlan plan;
};

std::vector<NamedPlan> every_plan() {
  return {{"identity", NormalizationPlan{}},
          {"pose10", NormalizationPlan::pose10()},
          {"from_layout(pose10)", NormalizationPlan::from_layout(PlanarLayout::pose10())},
          {"from_layout(planar_sequence(5))",
           NormalizationPlan::from_layout(PlanarLayout::planar_sequence(5))},
          {"min_max only", NormalizationPlan{{}, {0, 1, 2, 3, 4, 5, 6, 7, 8, 9}}}};
}

double max_abs_difference(const Tensor& a, const Tensor& b) {
  const std::vector<double> x = a.to_vector(), y = b.to_vector();
  EXPECT_EQ(x.size(), y.size());
  double worst = 0;
  for (size_t i = 0; i < x.size(); ++i) worst = std::max(worst, std::abs(x[i] - y[i]));
  return worst;
}

TEST(Normalizer, UnnormalizeInvertsNormalizeForEveryPlan) {
  for (const NamedPlan& p : every_plan()) {
    Rng rng(3);
    const Tensor data = training_data(rng);
    Normalizer n(kDim);
    n.fit(data, p.plan);
    // Points inside and outside the training range, with a leading batch shape of [4, 3].
    const Tensor x = Tensor::uniform({4, 3, kDim}, -5, 5, rng);
    EXPECT_LT(max_abs_difference(n.unnormalize(n.normalize(x)), x), 1e-5) << p.name;
    const Tensor y = Tensor::uniform({4, 3, kDim}, -1, 1, rng);
    EXPECT_LT(max_abs_difference(n.normalize(n.unnormalize(y)), y), 1e-5) << p.name;
  }
}

TEST(Normalizer, FitsTheDocumentedRanges) {
  Rng rng(4);
  const Tensor data = training_data(rng);
  const std::vector<double> v = data.to_vector();
  auto column = [&](int64_t j) {
    std::vector<double> c;
    for (int64_t r = 0; r < kRows; ++r) c.push_back(v[r * kDim + j]);
    return c;
  };
  Normalizer n(kDim);
  n.fit(data, NormalizationPlan::pose10());
  const std::vector<double> scale = n.scale().to_vector(), offset = n.offset().to_vector();
  // (x, y): one symmetric range [-m, m], m = max |x|, |y| (here |x| reaches almost 3).
  double m = 0;
  for (int64_t j : {0, 1}) {
    for (double x : column(j)) m = std::max(m, std::abs(x));
  }
  EXPECT_NEAR(scale[0], 1.0 / m, 1e-6);
  EXPECT_NEAR(scale[1], 1.0 / m, 1e-6);
  EXPECT_EQ(offset[0], 0.0);
  EXPECT_EQ(offset[1], 0.0);
  // z: [min, max] -> [-1, 1].
  const std::vector<double> z = column(2);
  const double lo = *std::min_element(z.begin(), z.end()),
               hi = *std::max_element(z.begin(), z.end());
  EXPECT_NEAR(scale[2], 2.0 / (hi - lo), 1e-5);
  EXPECT_NEAR(offset[2], 0.5 * (hi + lo), 1e-6);
  // The 6D rotation and the gripper are left as they are.
  for (int64_t j = 3; j < kDim; ++j) {
    EXPECT_EQ(scale[j], 1.0) << j;
    EXPECT_EQ(offset[j], 0.0) << j;
  }
  // A constant min-max feature keeps scale 1 (and is centred).
  Normalizer all(kDim);
  all.fit(data, every_plan().back().plan);
  EXPECT_EQ(all.scale().to_vector()[9], 1.0);
  EXPECT_NEAR(all.offset().to_vector()[9], 0.7, 1e-6);
}

// Rotation by `angle` about z of pose10 vectors [..., 10]: the position's (x, y) and each
// column (R0k, R1k) of the rotation rows, the pairs of PlanarLayout::pose10().
Tensor rotate_pose10(const Tensor& x, double angle) {
  std::vector<double> v = x.to_vector();
  const double c = std::cos(angle), s = std::sin(angle);
  for (size_t row = 0; row < v.size() / kDim; ++row) {
    for (auto [a, b] : PlanarLayout::pose10().vectors) {
      double& p = v[row * kDim + a];
      double& q = v[row * kDim + b];
      const double rp = c * p - s * q, rq = s * p + c * q;
      p = rp;
      q = rq;
    }
  }
  return Tensor::from_vector(x.shape(), std::span<const double>(v)).to(x.dtype());
}

TEST(Normalizer, CommutesWithRotationsOfPlanarPairs) {
  for (const NamedPlan& p : {every_plan()[1], every_plan()[2]}) {
    Rng rng(5);
    Normalizer n(kDim);
    n.fit(training_data(rng), p.plan);
    const Tensor x = Tensor::uniform({50, kDim}, -2, 2, rng);
    for (double angle : {0.3, M_PI / 4, 2.0, -2.7}) {
      EXPECT_LT(max_abs_difference(n.normalize(rotate_pose10(x, angle)),
                                   rotate_pose10(n.normalize(x), angle)),
                1e-5)
          << p.name << ", angle " << angle;
    }
  }
  // Without the shared range (x and y min-max on their own) it would not commute.
  Rng rng(5);
  Normalizer separate(kDim);
  separate.fit(training_data(rng), NormalizationPlan{{}, {0, 1}});
  const Tensor x = Tensor::uniform({50, kDim}, -2, 2, rng);
  EXPECT_GT(max_abs_difference(separate.normalize(rotate_pose10(x, 0.3)),
                               rotate_pose10(separate.normalize(x), 0.3)),
            0.1);
}

}  // namespace
}  // namespace efflow
