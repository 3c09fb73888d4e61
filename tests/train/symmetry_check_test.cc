// fixed_directions: which planar pairs of a layout point one way in every row (the data an
// equivariant policy cannot produce without an observation pointing one way too).
#include "efflow/train/symmetry_check.h"

#include <gtest/gtest.h>

#include <cmath>

namespace efflow {
namespace {

// Rows [m, 5] of the layout {(0, 1), (2, 3)} + scalar 4: pair (0, 1) at angle a(r), length
// 0.5; pair (2, 3) at angle b(r), length `second_length`; the scalar 7.
template <typename A, typename B>
Tensor rows_of(int64_t m, A a, B b, double second_length) {
  std::vector<float> v;
  for (int64_t r = 0; r < m; ++r) {
    v.insert(v.end(),
             {static_cast<float>(0.5 * std::cos(a(r))), static_cast<float>(0.5 * std::sin(a(r))),
              static_cast<float>(second_length * std::cos(b(r))),
              static_cast<float>(second_length * std::sin(b(r))), 7.0f});
  }
  return Tensor::from_vector({m, 5}, std::span<const float>(v));
}

PlanarLayout two_pairs_and_a_scalar() { return PlanarLayout{{{0, 1}, {2, 3}}, {4}}; }

TEST(FixedDirections, APairPointingOneWayIsFoundAndOneTurningAroundIsNot) {
  // Pair (0, 1) always at 0.3 rad; pair (2, 3) evenly around the circle.
  const Tensor rows = rows_of(
      64, [](int64_t) { return 0.3; }, [](int64_t r) { return 2 * M_PI * r / 64; }, 1.0);
  const std::vector<FixedDirection> fixed = fixed_directions(rows, two_pairs_and_a_scalar());
  ASSERT_EQ(fixed.size(), 1u);
  EXPECT_EQ(fixed[0].x, 0);
  EXPECT_EQ(fixed[0].y, 1);
  EXPECT_NEAR(fixed[0].resultant, 1.0, 1e-6);
}

TEST(FixedDirections, TheThresholdIsOnTheMeanResultantLength) {
  // Angles +-d about 1 rad, half each: the mean resultant length is cos(d).
  const double d = 0.4;
  const Tensor rows = rows_of(
      32, [&](int64_t r) { return 1.0 + (r % 2 ? d : -d); },
      [](int64_t r) { return 2 * M_PI * r / 32; }, 1.0);
  const std::vector<FixedDirection> fixed =
      fixed_directions(rows, two_pairs_and_a_scalar(), /*threshold=*/std::cos(d) - 1e-4);
  ASSERT_EQ(fixed.size(), 1u);
  EXPECT_NEAR(fixed[0].resultant, std::cos(d), 1e-5);
  EXPECT_TRUE(fixed_directions(rows, two_pairs_and_a_scalar(), std::cos(d) + 1e-4).empty());
}

TEST(FixedDirections, APairTooShortToHaveADirectionIsSkipped) {
  // Both pairs point one way; the second is 1e-5 long (a z axis pointing straight down has
  // planar parts of that size), under min_length.
  const Tensor rows = rows_of(
      16, [](int64_t) { return 2.0; }, [](int64_t) { return -1.0; }, 1e-5);
  const std::vector<FixedDirection> fixed = fixed_directions(rows, two_pairs_and_a_scalar());
  ASSERT_EQ(fixed.size(), 1u);
  EXPECT_EQ(fixed[0].x, 0);
  EXPECT_EQ(fixed_directions(rows, two_pairs_and_a_scalar(), 0.95, /*min_length=*/1e-6).size(), 2u);
}

TEST(FixedDirections, NoRowsHaveNoDirection) {
  EXPECT_TRUE(fixed_directions(Tensor::zeros({0, 5}), two_pairs_and_a_scalar()).empty());
}

}  // namespace
}  // namespace efflow
