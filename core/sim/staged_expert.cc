#include "efflow/sim/staged_expert.h"

#include <algorithm>
#include <cmath>
#include <memory>
#include <optional>

#include "efflow/sim/ik.h"
#include "efflow/sim/panda.h"

namespace efflow::sim {

double wrap_angle(double a) { return std::remainder(a, 2 * M_PI); }

Eigen::Isometry3d top_down_pose(const Eigen::Vector3d& position, double yaw_rad) {
  Eigen::Isometry3d t = Eigen::Isometry3d::Identity();
  t.translation() = position;
  t.linear() = (Eigen::AngleAxisd(yaw_rad, Eigen::Vector3d::UnitZ()) *
                Eigen::AngleAxisd(M_PI, Eigen::Vector3d::UnitX()))
                   .toRotationMatrix();
  return t;
}

double symmetric_yaw(double yaw, double period, double reference, int pick) {
  std::vector<double> candidates;
  const int n = static_cast<int>(std::lround(2 * M_PI / period));
  for (int k = 0; k < n; ++k)
    candidates.push_back(reference + wrap_angle(yaw + k * period - reference));
  std::sort(candidates.begin(), candidates.end(),
            [&](double a, double b) { return std::abs(a - reference) < std::abs(b - reference); });
  return candidates[std::clamp<size_t>(pick, 0, candidates.size() - 1)];
}

double rest_tool_yaw() {
  const PandaModel& m = PandaModel::standard();
  return yaw_of(TabletopTask::robot_base_pose() * panda_tcp_pose(m, m.q_rest));
}

namespace {
// Whether the hand (0.2 m along the finger axis, 0.05 m across) at a top-down grasp at `at` with
// tool yaw `yaw` covers a body of radius up to 3.5 cm centred at `body` (plan view).
bool hand_covers(const Eigen::Vector2d& at, double yaw, const Eigen::Vector2d& body) {
  const Eigen::Vector2d fingers(std::sin(yaw), -std::cos(yaw));  // the tool's y axis
  const Eigen::Vector2d d = body - at;
  constexpr double kBody = 0.035;
  return std::abs(d.dot(fingers)) < 0.1 + kBody &&
         std::abs(d.x() * fingers.y() - d.y() * fingers.x()) < 0.025 + kBody;
}
}  // namespace

std::vector<Stage> pick_stages(Rng& rng, ExpertModes modes, const std::string& object,
                               double period, double grasp_dz, double lift_z,
                               Eigen::Vector3d grasp_point, double yaw_offset,
                               std::vector<std::string> keep_clear) {
  const double reference = rest_tool_yaw();
  const bool second = rng.uniform() >= 0.5;  // drawn in both modes: the stream stays the same
  const int pick = modes == ExpertModes::kBoth && second ? 1 : 0;
  const double approach_h = uniform(rng, 0.06, 0.12);
  const double speed = uniform(rng, 0.015, 0.025);
  const int close_hold = static_cast<int>(rng.uniform_int(4, 8));
  auto grasp_yaw = [=](const TabletopTask& t) {
    const double yaw = yaw_of(t.body_pose(object)) + yaw_offset;
    // The second-nearest grasp only while it keeps the wrist within ~100 degrees of its rest
    // yaw; further turns run joint 7 into its limits (for objects symmetric only under pi).
    auto candidate = [&](int k) {
      const double y = symmetric_yaw(yaw, period, reference, k);
      return std::abs(y - reference) < 1.75 ? y : symmetric_yaw(yaw, period, reference, 0);
    };
    const Eigen::Vector2d at = (t.body_pose(object) * grasp_point).head<2>();
    auto blocked = [&](double y) {
      for (const std::string& name : keep_clear)
        if (hand_covers(at, y, t.body_pose(name).translation().head<2>())) return true;
      return false;
    };
    const double chosen = candidate(pick), other = candidate(1 - pick);
    return blocked(chosen) && !blocked(other) ? other : chosen;
  };
  std::vector<Stage> stages;
  if (!keep_clear.empty()) {
    // Across to above the object at the height the tool has (at least the approach height),
    // so that the open fingers do not clip what is to be kept clear on the way down.
    auto start_z = std::make_shared<std::optional<double>>();
    Stage across;
    across.target = [=](const TabletopTask& t) {
      if (!*start_z) *start_z = t.tcp_pose().translation().z();
      Eigen::Vector3d p = t.body_pose(object) * grasp_point + Eigen::Vector3d(0, 0, approach_h);
      p.z() = std::max(p.z(), **start_z);
      return top_down_pose(p, grasp_yaw(t));
    };
    across.speed_m_per_step = speed;
    across.tolerance_m = 0.01;
    stages.push_back(across);
  }
  Stage above;
  above.target = [=](const TabletopTask& t) {
    return top_down_pose(t.body_pose(object) * grasp_point + Eigen::Vector3d(0, 0, approach_h),
                         grasp_yaw(t));
  };
  above.speed_m_per_step = speed;
  above.tolerance_m = 0.01;
  stages.push_back(above);
  Stage descend;
  descend.target = [=](const TabletopTask& t) {
    return top_down_pose(t.body_pose(object) * grasp_point + Eigen::Vector3d(0, 0, grasp_dz),
                         grasp_yaw(t));
  };
  descend.speed_m_per_step = 0.6 * speed;
  descend.tolerance_m = 0.004;
  stages.push_back(descend);
  // Close where the tool is (the object would be dragged along if the target followed it).
  auto hold_here = std::make_shared<std::optional<Eigen::Isometry3d>>();
  Stage close;
  close.target = [=](const TabletopTask& t) {
    if (!*hold_here) *hold_here = t.tcp_pose();
    return **hold_here;
  };
  close.gripper = 1.0;
  close.hold_steps = close_hold;
  close.tolerance_m = 0.02;
  stages.push_back(close);
  Stage lift;
  lift.target = [=](const TabletopTask& t) {
    Eigen::Isometry3d p = hold_here->value_or(t.tcp_pose());
    p.translation().z() = lift_z;
    return p;
  };
  lift.gripper = 1.0;
  lift.speed_m_per_step = speed;
  lift.tolerance_m = 0.01;
  stages.push_back(lift);
  return stages;
}

std::function<Eigen::Isometry3d(const TabletopTask&)> stay_where_first_seen(
    Eigen::Vector3d offset) {
  auto first = std::make_shared<std::optional<Eigen::Isometry3d>>();
  return [first, offset](const TabletopTask& t) {
    if (!*first) {
      Eigen::Isometry3d p = t.tcp_pose();
      p.translation() += offset;
      *first = p;
    }
    return **first;
  };
}

std::vector<Stage> place_stages(Rng& rng, const std::string& object,
                                std::function<Eigen::Vector3d(const TabletopTask&)> goal,
                                double clearance_m, PlaceYaw yaw, int final_hold_steps) {
  const double speed = uniform(rng, 0.015, 0.025);
  auto rotation = std::make_shared<std::optional<Eigen::Matrix3d>>();
  // Tool target that puts the object's origin at `where`, using the live grasp offset.
  auto carry = [=](const TabletopTask& t, const Eigen::Vector3d& where) {
    const Eigen::Isometry3d tcp = t.tcp_pose();
    const Eigen::Isometry3d obj = t.body_pose(object);
    if (!*rotation) {
      Eigen::Matrix3d r = tcp.linear();
      if (yaw.goal_yaw) {
        // Of the turns that bring the object's yaw to the goal's (modulo its symmetry), the one
        // whose tool poses above and at the goal the IK reaches, then the one nearest the rest
        // yaw (wrist limits), then the one closest to the arm's base.
        const double base = std::remainder(yaw.goal_yaw(t) - yaw_of(obj), yaw.yaw_period);
        const double tool_yaw = yaw_of(tcp);
        const Eigen::Vector3d offset =
            tcp.linear().transpose() * (obj.translation() - tcp.translation());
        const Eigen::Isometry3d arm_base = TabletopTask::robot_base_pose();
        const Eigen::Vector3d goal_now = goal(t);
        const Panda& panda = t.world().panda();
        const PandaIk ik(panda.model());
        double turn = base, best = 1e9;
        for (int k = -4; k <= 4; ++k) {
          const double candidate = base + k * yaw.yaw_period;
          if (std::abs(candidate) > M_PI + 1e-9) continue;
          Eigen::Isometry3d pose = Eigen::Isometry3d::Identity();
          pose.linear() =
              Eigen::AngleAxisd(candidate, Eigen::Vector3d::UnitZ()).toRotationMatrix() *
              tcp.linear();
          pose.translation() = goal_now - pose.linear() * offset;
          Eigen::Isometry3d above = pose;
          above.translation().z() += clearance_m;
          const IkResult at_goal = ik.solve(arm_base.inverse() * pose, panda.arm_positions());
          const IkResult at_above = ik.solve(arm_base.inverse() * above, at_goal.q);
          const double score = (at_goal.ok && at_above.ok ? 0.0 : 100.0) +
                               std::abs(wrap_angle(tool_yaw + candidate - rest_tool_yaw())) +
                               (pose.translation() - arm_base.translation()).head<2>().norm();
          if (score < best) {
            best = score;
            turn = candidate;
          }
        }
        r = Eigen::AngleAxisd(turn, Eigen::Vector3d::UnitZ()).toRotationMatrix() * r;
      }
      *rotation = r;
    }
    // The grasp offset in the tool frame, so the object lands on `where` after turning.
    const Eigen::Vector3d offset_in_tool =
        tcp.linear().transpose() * (obj.translation() - tcp.translation());
    Eigen::Isometry3d p = Eigen::Isometry3d::Identity();
    p.linear() = **rotation;
    p.translation() = where - p.linear() * offset_in_tool;
    return p;
  };
  std::vector<Stage> stages;
  Stage over;
  over.target = [=](const TabletopTask& t) {
    return carry(t, goal(t) + Eigen::Vector3d(0, 0, clearance_m));
  };
  over.gripper = 1.0;
  over.speed_m_per_step = speed;
  over.tolerance_m = 0.01;
  stages.push_back(over);
  Stage lower;
  lower.target = [=](const TabletopTask& t) { return carry(t, goal(t)); };
  lower.gripper = 1.0;
  lower.speed_m_per_step = 0.4 * speed;
  lower.tolerance_m = 0.004;
  lower.hold_steps = static_cast<int>(rng.uniform_int(0, 3));
  stages.push_back(lower);
  Stage open;
  open.target = stay_where_first_seen();
  open.gripper = -1.0;
  open.hold_steps = static_cast<int>(rng.uniform_int(3, 6));
  open.tolerance_m = 0.02;
  stages.push_back(open);
  Stage retreat;
  retreat.target = stay_where_first_seen(Eigen::Vector3d(0, 0, uniform(rng, 0.06, 0.1)));
  retreat.gripper = -1.0;
  retreat.speed_m_per_step = speed;
  retreat.tolerance_m = 0.01;
  retreat.hold_steps = final_hold_steps;
  stages.push_back(retreat);
  return stages;
}

std::vector<double> StagedExpert::act(const Task& base) {
  const auto& task = dynamic_cast<const TabletopTask&>(base);
  if (!started_) {
    command_ = task.tcp_pose();
    started_ = true;
  }
  while (stage_ < stages_.size()) {
    const Stage& s = stages_[stage_];
    const Eigen::Isometry3d target = s.target(task);
    gripper_ = s.gripper;
    // Step the command towards the target at bounded speed.
    const Eigen::Vector3d dp = target.translation() - command_.translation();
    const double dist = dp.norm();
    command_.translation() += dist > s.speed_m_per_step ? dp * (s.speed_m_per_step / dist) : dp;
    const Eigen::Quaterniond q_cmd(command_.linear()), q_target(target.linear());
    const double angle = q_cmd.angularDistance(q_target);
    const double t = angle > s.turn_rad_per_step ? s.turn_rad_per_step / angle : 1.0;
    command_.linear() = q_cmd.slerp(t, q_target).toRotationMatrix();
    const bool command_there = dist <= s.speed_m_per_step && t >= 1.0;
    const bool tool_there =
        (task.tcp_pose().translation() - target.translation()).norm() <= s.tolerance_m;
    const bool early = s.done && s.done(task);
    if ((command_there && tool_there) || early) {
      if (held_ >= s.hold_steps || early) {
        ++stage_;
        held_ = 0;
        if (early) continue;
      } else {
        ++held_;
      }
    }
    break;
  }
  std::vector<double> action(7);
  pose_to_action(command_, gripper_, action.data());
  return action;
}

}  // namespace efflow::sim
