#include "efflow/sim/controller.h"

#include <algorithm>
#include <cmath>

#include "efflow/base/error.h"

namespace efflow::sim {

ArmController::ArmController(World& world, ControllerSettings settings)
    : world_(world), settings_(settings), ik_(world.panda().model()) {
  substeps_ = static_cast<int>(std::lround(1.0 / (settings_.control_hz * world.settings().dt_s)));
  EFFLOW_CHECK(substeps_ >= 1) << "physics step longer than the control period";
}

ControlReport ArmController::apply(const Eigen::Isometry3d& tcp_target, double gripper) {
  Panda& panda = world_.panda();
  const Vector7d q_now = panda.arm_positions();
  const IkResult ik = ik_.solve(panda.base_pose().inverse() * tcp_target, q_now);
  ControlReport report;
  report.ik_ok = ik.ok;
  report.ik_position_error_m = ik.position_error_m;
  // An unreachable target still moves the arm to the closest bounded solution; callers see
  // the failure in the report.
  Vector7d delta = ik.q - q_now;
  const double largest = delta.cwiseAbs().maxCoeff();
  if (largest > settings_.max_joint_step_rad) delta *= settings_.max_joint_step_rad / largest;
  const double g = std::clamp(gripper, -1.0, 1.0);
  panda.set_finger_target(0.5 * (1.0 - g) * panda.model().finger_max_m);
  for (int s = 1; s <= substeps_; ++s) {
    panda.set_arm_target(q_now + delta * (static_cast<double>(s) / substeps_));
    world_.step();
  }
  return report;
}

Eigen::Isometry3d action_pose(const double* a) {
  Eigen::Isometry3d pose = Eigen::Isometry3d::Identity();
  pose.translation() = Eigen::Vector3d(a[0], a[1], a[2]);
  const Eigen::Vector3d r(a[3], a[4], a[5]);
  const double angle = r.norm();
  if (angle > 1e-12) pose.linear() = Eigen::AngleAxisd(angle, r / angle).toRotationMatrix();
  return pose;
}

void pose_to_action(const Eigen::Isometry3d& pose, double gripper, double* a) {
  const Eigen::AngleAxisd aa(pose.linear());
  const Eigen::Vector3d r = aa.axis() * aa.angle();
  for (int i = 0; i < 3; ++i) {
    a[i] = pose.translation()(i);
    a[3 + i] = r(i);
  }
  a[6] = gripper;
}

}  // namespace efflow::sim
