// The 7-D task action <-> 10-D pose conversion: round trip, Gram-Schmidt on perturbed rows, and
// that converting commutes with a rotation of the scene about z (the symmetry the equivariant
// policy relies on: PlanarLayout::pose10 must describe how the 10-D pose turns).
#include "efflow/policy/pose.h"

#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <cmath>
#include <numbers>

#include "efflow/policy/geometry.h"

namespace efflow {
namespace {

std::array<double, 7> action(double x, double y, double z, Eigen::Vector3d axis, double angle,
                             double g) {
  const Eigen::Vector3d v = axis.normalized() * angle;
  return {x, y, z, v.x(), v.y(), v.z(), g};
}

Eigen::Matrix3d matrix_of(const std::array<double, 7>& a) {
  const Eigen::Vector3d v(a[3], a[4], a[5]);
  if (v.norm() < 1e-12) return Eigen::Matrix3d::Identity();
  return Eigen::AngleAxisd(v.norm(), v.normalized()).toRotationMatrix();
}

const std::array<double, 7> kActions[] = {
    action(0.1, -0.2, 0.3, {0, 0, 1}, 0.0, -1),  // identity rotation
    action(0.4, 0.1, 0.05, {1, 0, 0}, 3.1, 1),   // tool pointing down, near pi
    action(-0.3, 0.2, 0.2, {0.3, -0.5, 0.8}, 1.2, 0.3), action(0, 0, 0.5, {-1, 2, 0.5}, 2.5, -0.7)};

TEST(Pose10, RoundTripGivesTheSamePoseAndGripper) {
  for (const auto& a : kActions) {
    const std::array<double, 10> p = pose10_from_task_action(a);
    const std::array<double, 7> back = task_action_from_pose10(p);
    for (int i : {0, 1, 2, 6}) EXPECT_NEAR(back[i], a[i], 1e-12);
    // Axis-angle is not unique near pi: compare the matrices.
    EXPECT_LT((matrix_of(back) - matrix_of(a)).norm(), 1e-9);
  }
}

TEST(Pose10, HoldsTheFirstTwoRowsOfTheRotation) {
  const auto a = kActions[2];
  const Eigen::Matrix3d r = matrix_of(a);
  const std::array<double, 10> p = pose10_from_task_action(a);
  for (int j = 0; j < 3; ++j) {
    EXPECT_NEAR(p[3 + j], r(0, j), 1e-12);
    EXPECT_NEAR(p[6 + j], r(1, j), 1e-12);
  }
}

TEST(Pose10, GramSchmidtRecoversTheRotationFromPerturbedRows) {
  const auto a = kActions[2];
  std::array<double, 10> p = pose10_from_task_action(a);
  // Scale the first row and add a component of it to the second: Gram-Schmidt undoes both.
  for (int j = 0; j < 3; ++j) p[3 + j] *= 2.5;
  for (int j = 0; j < 3; ++j) p[6 + j] += 0.7 * p[3 + j];
  EXPECT_LT((matrix_of(task_action_from_pose10(p)) - matrix_of(a)).norm(), 1e-9);
}

TEST(Pose10, ConversionCommutesWithRotationsAboutZ) {
  const PlanarLayout layout = PlanarLayout::pose10();
  for (double angle : {std::numbers::pi / 2, 1.1, -2.3}) {
    const Eigen::Matrix3d g = Eigen::AngleAxisd(angle, Eigen::Vector3d::UnitZ()).toRotationMatrix();
    for (const auto& a : kActions) {
      // Turn the action in the world: position and orientation both by g.
      const Eigen::Vector3d pos = g * Eigen::Vector3d(a[0], a[1], a[2]);
      const Eigen::AngleAxisd turned(g * matrix_of(a));
      const Eigen::Vector3d v = turned.axis() * turned.angle();
      const std::array<double, 7> ga = {pos.x(), pos.y(), pos.z(), v.x(), v.y(), v.z(), a[6]};
      // ... equals turning the 10-D pose as pose10's layout says.
      std::array<double, 10> p = pose10_from_task_action(a);
      const double c = std::cos(angle), s = std::sin(angle);
      for (auto [i, j] : layout.vectors) {
        const double x = p[i], y = p[j];
        p[i] = c * x - s * y;
        p[j] = s * x + c * y;
      }
      const std::array<double, 10> expected = pose10_from_task_action(ga);
      for (int i = 0; i < 10; ++i) EXPECT_NEAR(p[i], expected[i], 1e-12) << "entry " << i;
    }
  }
}

TEST(Rotation6d, QuaternionRowsMatchTheMatrix) {
  const Eigen::Quaterniond q(Eigen::AngleAxisd(0.9, Eigen::Vector3d(1, -2, 0.5).normalized()));
  const std::array<double, 4> xyzw = {q.x(), q.y(), q.z(), q.w()};
  const std::array<double, 6> rows = rotation6d_from_quat_xyzw(xyzw);
  const Eigen::Matrix3d r = q.toRotationMatrix();
  for (int j = 0; j < 3; ++j) {
    EXPECT_NEAR(rows[j], r(0, j), 1e-12);
    EXPECT_NEAR(rows[3 + j], r(1, j), 1e-12);
  }
  // -q is the same rotation: the rows are single-valued where the quaternion is not.
  const std::array<double, 4> neg = {-q.x(), -q.y(), -q.z(), -q.w()};
  const std::array<double, 6> rows_neg = rotation6d_from_quat_xyzw(neg);
  for (int i = 0; i < 6; ++i) EXPECT_NEAR(rows_neg[i], rows[i], 1e-12);
}

}  // namespace
}  // namespace efflow
