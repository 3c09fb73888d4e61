// A scripted expert built from stages: each stage names a tool target (recomputed every step
// from the live scene, so the expert closes the loop), a gripper command, a speed, and how
// many steps to hold once there. The commanded pose moves towards the target at bounded
// linear and angular speed; a stage ends when the command has reached its target, the tool is
// within tolerance and the hold is over. Task experts randomise the stages they build (grasp
// among symmetric ones, heights, speeds, holds) so demonstrations are multimodal.
//
// Depends on: tabletop_task.h.
#pragma once

#include <cmath>
#include <functional>
#include <vector>

#include "efflow/sim/tabletop_task.h"

namespace efflow::sim {

struct Stage {
  std::function<Eigen::Isometry3d(const TabletopTask&)> target;
  double gripper = -1.0;           // -1 open .. +1 closed
  double speed_m_per_step = 0.02;  // 0.4 m/s at 20 Hz
  double turn_rad_per_step = 0.15;
  int hold_steps = 0;
  double tolerance_m = 0.006;
  // Optional: ends the stage early (e.g. when the fingers have closed on something).
  std::function<bool(const TabletopTask&)> done;
};

class EFFLOW_EXPORT StagedExpert : public Expert {
 public:
  explicit StagedExpert(std::vector<Stage> stages) : stages_(std::move(stages)) {}
  std::vector<double> act(const Task& task) override;
  bool finished() const { return stage_ >= stages_.size(); }
  size_t stage() const { return stage_; }

 private:
  std::vector<Stage> stages_;
  size_t stage_ = 0;
  int held_ = 0;
  bool started_ = false;
  Eigen::Isometry3d command_ = Eigen::Isometry3d::Identity();
  double gripper_ = -1.0;
};

// A top-down tool pose (tool z pointing down) with the given yaw about the vertical.
EFFLOW_EXPORT Eigen::Isometry3d top_down_pose(const Eigen::Vector3d& position, double yaw_rad);
// Among yaw + k * period (k integer), the one closest to `reference` after adding `offset`
// choices: returns the candidate nearest `reference`, or the `pick`-th nearest.
EFFLOW_EXPORT double symmetric_yaw(double yaw, double period, double reference, int pick);
EFFLOW_EXPORT double wrap_angle(double a);
// Yaw of the tool at the arm's rest posture (grasp yaws are chosen near it to keep the wrist
// inside its limits).
EFFLOW_EXPORT double rest_tool_yaw();
// Stages that grasp `object` (symmetric in yaw with `period`) from above at `grasp_point` (in
// the object's frame) raised by `grasp_dz`, close, and lift it straight up to tool height
// `lift_z`. The grasp yaw follows the object's yaw plus `yaw_offset`. Random: which of the two
// grasps nearest the rest yaw (kBoth only), approach height, speed, closing time. When the
// chosen grasp would put the 20 cm wide hand over a body in `keep_clear` (a stack already
// built), the other grasp is taken if it does not; and the tool first moves across at its
// present height.
EFFLOW_EXPORT std::vector<Stage> pick_stages(Rng& rng, ExpertModes modes, const std::string& object,
                                             double period, double grasp_dz, double lift_z,
                                             Eigen::Vector3d grasp_point = Eigen::Vector3d::Zero(),
                                             double yaw_offset = 0.0,
                                             std::vector<std::string> keep_clear = {});

// With `goal_yaw` set, place_stages also turns the tool so that the object's yaw matches
// goal_yaw(task) modulo `yaw_period` (the object's symmetry).
struct PlaceYaw {
  std::function<double(const TabletopTask&)> goal_yaw;
  double yaw_period = 2 * M_PI;
};
// Stages that carry the grasped `object` so that its origin goes to `goal(task)` (first above
// it by `clearance_m`, then down), open the gripper there and retreat upwards, holding there
// for `final_hold_steps`.
EFFLOW_EXPORT std::vector<Stage> place_stages(
    Rng& rng, const std::string& object, std::function<Eigen::Vector3d(const TabletopTask&)> goal,
    double clearance_m, PlaceYaw yaw = {}, int final_hold_steps = 1000);
// A target that stays where the tool was when the stage first asked for it.
EFFLOW_EXPORT std::function<Eigen::Isometry3d(const TabletopTask&)> stay_where_first_seen(
    Eigen::Vector3d offset = Eigen::Vector3d::Zero());

}  // namespace efflow::sim
