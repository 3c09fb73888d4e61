// Helpers for the per-task tests: run a task's scripted expert for an episode, and check that
// a rotated reset rotates the scene.
#pragma once

#include <gtest/gtest.h>

#include "efflow/sim/tabletop_task.h"

namespace efflow::sim::testing {

struct EpisodeResult {
  bool success = false;
  int steps = 0;
  std::vector<std::vector<double>> actions;
};

inline EpisodeResult run_expert(Task& task, uint64_t seed, const std::string& variant,
                                double rotation = 0.0) {
  task.reset(seed, variant, rotation);
  std::unique_ptr<Expert> expert = task.make_expert(seed + 1000);
  EpisodeResult r;
  for (int t = 0; t < task.horizon(); ++t) {
    r.actions.push_back(expert->act(task));
    task.step(r.actions.back());
    r.steps = t + 1;
    if (task.success()) {
      r.success = true;
      break;
    }
  }
  return r;
}

// Every observed object position is the unrotated one turned by `angle` about z.
inline void expect_rotated_reset(Task& task, const std::string& variant, double angle) {
  task.reset(7, variant, 0.0);
  const ObservationDict plain = task.observe(false);
  task.reset(7, variant, angle);
  const ObservationDict turned = task.observe(false);
  const Eigen::Matrix3d rz = Eigen::AngleAxisd(angle, Eigen::Vector3d::UnitZ()).toRotationMatrix();
  int checked = 0;
  for (const auto& [key, value] : plain) {
    if (key.rfind("robot0_", 0) == 0 || key.size() < 4 || key.substr(key.size() - 4) != "_pos")
      continue;
    const Eigen::Vector3d p(value.f32[0], value.f32[1], value.f32[2]);
    const auto& q = turned.at(key).f32;
    EXPECT_LT((rz * p - Eigen::Vector3d(q[0], q[1], q[2])).norm(), 1e-5) << key;
    ++checked;
  }
  EXPECT_GT(checked, 0);
  // The robot does not rotate with the scene.
  EXPECT_EQ(plain.at("robot0_joint_pos").f32, turned.at("robot0_joint_pos").f32);
}

}  // namespace efflow::sim::testing
