// Inverse kinematics of the Panda with Ceres: bounded least squares on the 7 joints for a
// target tool pose (position + orientation), warm-started from the current joints, with a
// small pull towards a rest posture that resolves the redundancy. A solution that misses the
// target by more than the tolerances is reported as a failure, never returned silently.
//
// Depends on: panda_model.h, Ceres (in ik.cc only).
#pragma once

#include <Eigen/Geometry>

#include "efflow/sim/panda_model.h"
#include "efflow_export.h"

namespace efflow::sim {

struct IkOptions {
  double position_weight = 10.0;    // per metre
  double orientation_weight = 3.0;  // per unit of rotation-matrix difference
  double rest_weight = 2e-3;        // per radian of distance from the rest posture
  int max_iterations = 30;
  double position_tolerance_m = 3e-3;
  double rotation_tolerance_rad = 0.03;
};

struct IkResult {
  Vector7d q = Vector7d::Zero();
  bool ok = false;
  double position_error_m = 0;
  double rotation_error_rad = 0;
  int iterations = 0;
};

class EFFLOW_EXPORT PandaIk {
 public:
  explicit PandaIk(const PandaModel& model, IkOptions options = {});
  // `target` is the tool pose in the arm's base frame.
  IkResult solve(const Eigen::Isometry3d& target, const Vector7d& q_start) const;
  const IkOptions& options() const { return options_; }

 private:
  const PandaModel& model_;
  IkOptions options_;
};

}  // namespace efflow::sim
