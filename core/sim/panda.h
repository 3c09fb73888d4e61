// The Panda arm in a World: a btMultiBody (7 revolute joints, a fixed hand, two prismatic
// fingers coupled by a gear constraint), position-controlled through btMultiBodyJointMotor
// (an implicit velocity-level PD with the Franka torque limits as impulse caps).
//
// Depends on: world.h, panda_model.h, Bullet.
#pragma once

#include <Eigen/Geometry>
#include <array>
#include <memory>
#include <vector>

#include "efflow/sim/panda_model.h"
#include "efflow/sim/world.h"
#include "efflow_export.h"

class btMultiBody;
class btMultiBodyJointMotor;
class btMultiBodyGearConstraint;
class btMultiBodyLinkCollider;
class btCollisionShape;

namespace efflow::sim {

class EFFLOW_EXPORT Panda {
 public:
  static constexpr int kLinkCount = 10;  // 7 arm links, hand, left and right finger
  static constexpr int kHandLink = 7, kLeftFinger = 8, kRightFinger = 9;
  static constexpr int kStateDof = 9;  // 7 arm joints + 2 fingers

  Panda(World& world, const Eigen::Isometry3d& base_pose, const PandaModel& model,
        PandaTool tool = PandaTool::kGripper);
  ~Panda();

  const PandaModel& model() const { return model_; }
  PandaTool tool() const { return tool_; }
  const Eigen::Isometry3d& base_pose() const { return base_pose_; }

  // Joint positions / velocities: 7 arm joints then the two fingers (opening of each, m).
  Eigen::Matrix<double, 9, 1> joint_positions() const;
  Eigen::Matrix<double, 9, 1> joint_velocities() const;
  Vector7d arm_positions() const { return joint_positions().head<7>(); }
  // Teleports the joints (and sets the motor targets there); for reset and set_state.
  void set_joint_state(const Eigen::Matrix<double, 9, 1>& q, const Eigen::Matrix<double, 9, 1>& qd);

  // Motor targets, held until changed. The finger target is each finger's opening in metres.
  void set_arm_target(const Vector7d& q);
  void set_finger_target(double opening_m);

  Eigen::Isometry3d tcp_pose() const;  // world frame, from the simulated links
  Eigen::Isometry3d link_pose(int link) const;

  const btCollisionObject* finger_object(int finger_link) const;
  const btCollisionObject* hand_object() const;

  std::vector<RenderItem> render_items() const;
  // Force of each finger motor (N); lower holds objects gently enough for contacts to settle.
  static constexpr double kFingerForceN = 20.0;
  // The pusher (PandaTool::kPusher): radius, and how far its lowest point lies below the tool
  // centre point (far enough that the closed fingertips clear a 2 cm high object). It is drawn
  // as a cylinder and collides as the sphere of that radius resting in its lower end.
  static constexpr double kPusherRadiusM = 0.015;
  static constexpr double kPusherTipBelowTcpM = 0.034;

 private:
  World& world_;
  const PandaModel& model_;
  PandaTool tool_;
  Eigen::Isometry3d base_pose_;
  Eigen::Isometry3d hand_com_in_hand_;
  btMultiBody* body_ = nullptr;
  std::vector<std::unique_ptr<btCollisionShape>> shapes_;
  std::vector<std::unique_ptr<btMultiBodyLinkCollider>> colliders_;
  std::vector<std::unique_ptr<btMultiBodyJointMotor>> motors_;
  std::unique_ptr<btMultiBodyGearConstraint> gear_;
  std::array<std::vector<RenderShape>, kLinkCount> link_shapes_;
  std::vector<RenderShape> tool_shapes_;  // on the hand, drawn in RenderLayer::kTool
  std::unique_ptr<btMultiBody> body_owner_;
};

}  // namespace efflow::sim
