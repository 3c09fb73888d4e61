// Distribution and path metrics of core/policy/metrics.h against hand computations.
#include "efflow/policy/metrics.h"

#include <gtest/gtest.h>

#include <array>
#include <cmath>

#include "efflow/tensor/ops.h"

namespace efflow {
namespace {

// A trace of one sample [1, 1, 2] through the given 2-D points at the given path times.
SampleTrace trace_through(const std::vector<std::array<float, 2>>& points,
                          const std::vector<double>& times) {
  SampleTrace trace;
  trace.times = times;
  for (const auto& p : points) trace.states.push_back(Tensor::from_vector({1, 1, 2}, {p[0], p[1]}));
  return trace;
}

TEST(VelocityChange, ZeroOnAStraightPathWhateverTheSpacing) {
  // x(t) = (1, 2) + t (3, -1), visited at uneven times: the velocity is constant.
  const std::vector<double> t = {0.0, 0.1, 0.5, 1.0};
  std::vector<std::array<float, 2>> x;
  for (double s : t) x.push_back({static_cast<float>(1 + 3 * s), static_cast<float>(2 - s)});
  EXPECT_NEAR(mean_velocity_change(trace_through(x, t)), 0.0, 1e-5);
}

TEST(VelocityChange, IsTheMeanNormOfVelocityDifferencesFromStates) {
  // Steps of dt = 0.5 and 0.25 and 0.25: v0 = (2, 0), v1 = (0, 4), v2 = (4, 4).
  const std::vector<double> t = {0.0, 0.5, 0.75, 1.0};
  const std::vector<std::array<float, 2>> x = {{0, 0}, {1, 0}, {1, 1}, {2, 2}};
  const double expected = (std::hypot(-2.0, 4.0) + std::hypot(4.0, 0.0)) / 2;
  EXPECT_NEAR(mean_velocity_change(trace_through(x, t)), expected, 1e-5);
}

TEST(VelocityChange, IgnoresWhatTheNetworkOutput) {
  // The outputs (e.g. epsilon predictions) do not enter: only states and times do.
  const std::vector<double> t = {0.0, 0.5, 1.0};
  SampleTrace a = trace_through({{0, 0}, {1, 0}, {1, 1}}, t);
  SampleTrace b = a;
  b.outputs = {Tensor::from_vector({1, 1, 2}, {7, 7}), Tensor::from_vector({1, 1, 2}, {-3, 9})};
  EXPECT_DOUBLE_EQ(mean_velocity_change(a), mean_velocity_change(b));
  EXPECT_NEAR(mean_velocity_change(a), std::hypot(-2.0, 2.0), 1e-5);
}

TEST(VelocityChange, NeedsTwoStepsAndIncreasingTimes) {
  EXPECT_THROW(mean_velocity_change(trace_through({{0, 0}, {1, 0}}, {0, 1})), InternalError);
  EXPECT_THROW(mean_velocity_change(trace_through({{0, 0}, {1, 0}, {2, 0}}, {0, 0.5, 0.5})),
               InternalError);
}

TEST(SlicedWasserstein, ZeroForIdenticalSetsAndTheShiftForAShiftedOne) {
  Rng rng(3);
  const Tensor a = Tensor::randn({500, 2}, rng);
  EXPECT_NEAR(sliced_wasserstein(a, a, 32, rng), 0.0, 1e-9);
  // A shift by s along every direction w projects to s.w: SW^2 = E_w[(s.w)^2] = |s|^2 / d.
  const Tensor b = a + 1.0;
  const double sw = sliced_wasserstein(a, b, 4000, rng);
  EXPECT_NEAR(sw, std::sqrt(2.0 / 2.0), 0.03);
}

}  // namespace
}  // namespace efflow
