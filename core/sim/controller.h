// The action controller: one 20 Hz action (absolute tool pose + gripper command) becomes
// joint targets through the IK, interpolated over the physics substeps of the control period.
// It keeps no state of its own between actions (the IK is warm-started from the measured
// joints), so a simulator state alone determines what the next action does (replay).
//
// Depends on: world.h, panda.h, ik.h.
#pragma once

#include <Eigen/Geometry>

#include "efflow/sim/ik.h"
#include "efflow/sim/panda.h"
#include "efflow/sim/world.h"
#include "efflow_export.h"

namespace efflow::sim {

struct ControllerSettings {
  double control_hz = 20.0;
  // Largest joint change per action (rad); bigger IK jumps are spread over several actions.
  double max_joint_step_rad = 0.35;
};

struct ControlReport {
  bool ik_ok = true;
  double ik_position_error_m = 0;
};

class EFFLOW_EXPORT ArmController {
 public:
  ArmController(World& world, ControllerSettings settings = {});
  // `tcp_target` in the world frame; gripper in [-1 (open), 1 (closed)].
  ControlReport apply(const Eigen::Isometry3d& tcp_target, double gripper);
  int substeps() const { return substeps_; }

 private:
  World& world_;
  ControllerSettings settings_;
  PandaIk ik_;
  int substeps_;
};

// Conversions of the 7-D action layout [x, y, z, axis-angle (3), gripper].
EFFLOW_EXPORT Eigen::Isometry3d action_pose(const double* action);
EFFLOW_EXPORT void pose_to_action(const Eigen::Isometry3d& pose, double gripper, double* action);

}  // namespace efflow::sim
