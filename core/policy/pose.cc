#include "efflow/policy/pose.h"

#include <Eigen/Geometry>
#include <cmath>

#include "efflow/base/error.h"

namespace efflow {
namespace {

std::array<double, 6> first_two_rows(const Eigen::Matrix3d& r) {
  return {r(0, 0), r(0, 1), r(0, 2), r(1, 0), r(1, 1), r(1, 2)};
}

}  // namespace

std::array<double, 10> pose10_from_task_action(std::span<const double> a) {
  EFFLOW_CHECK(a.size() == kTaskActionDim) << "pose10_from_task_action: got " << a.size();
  const Eigen::Vector3d axis_angle(a[3], a[4], a[5]);
  const double angle = axis_angle.norm();
  const Eigen::Matrix3d r = angle > 1e-12
                                ? Eigen::AngleAxisd(angle, axis_angle / angle).toRotationMatrix()
                                : Eigen::Matrix3d::Identity();
  const std::array<double, 6> rows = first_two_rows(r);
  return {a[0], a[1], a[2], rows[0], rows[1], rows[2], rows[3], rows[4], rows[5], a[6]};
}

std::array<double, 7> task_action_from_pose10(std::span<const double> p) {
  EFFLOW_CHECK(p.size() == kPoseActionDim) << "task_action_from_pose10: got " << p.size();
  const Eigen::Vector3d a1(p[3], p[4], p[5]), a2(p[6], p[7], p[8]);
  // Gram-Schmidt: b1 along the first row, b2 the second row made orthogonal to it, b3 = b1 x b2.
  const Eigen::Vector3d b1 = a1.normalized();
  const Eigen::Vector3d b2 = (a2 - b1.dot(a2) * b1).normalized();
  Eigen::Matrix3d r;
  r.row(0) = b1;
  r.row(1) = b2;
  r.row(2) = b1.cross(b2);
  const Eigen::AngleAxisd aa(r);
  const Eigen::Vector3d v = aa.axis() * aa.angle();
  return {p[0], p[1], p[2], v.x(), v.y(), v.z(), p[9]};
}

std::array<double, 6> rotation6d_from_quat_xyzw(std::span<const double> q) {
  EFFLOW_CHECK(q.size() == 4) << "rotation6d_from_quat_xyzw: got " << q.size();
  const Eigen::Quaterniond quat(q[3], q[0], q[1], q[2]);  // Eigen's constructor takes w first
  return first_two_rows(quat.normalized().toRotationMatrix());
}

}  // namespace efflow
