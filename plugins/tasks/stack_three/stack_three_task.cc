#include "stack_three_task.h"

namespace efflow::tasks {

namespace {
constexpr double kHalfA = 0.02, kHalfB = 0.025, kHalfC = 0.02;
}

StackThreeTask::StackThreeTask(sim::ExpertModes expert_modes)
    : TabletopTask({.name = "stack_three",
                    .variants = {"D0", "D1"},
                    .horizon = 500,
                    .expert_modes = expert_modes}) {}

std::vector<sim::BodySpec> StackThreeTask::bodies() const {
  sim::BodySpec a, b, c;
  a.name = "cubeA";
  a.parts = {sim::box_part(Eigen::Vector3d::Constant(kHalfA), {0.85f, 0.15f, 0.15f})};
  a.mass_kg = 0.064;
  b.name = "cubeB";
  b.parts = {sim::box_part(Eigen::Vector3d::Constant(kHalfB), {0.15f, 0.7f, 0.2f})};
  b.mass_kg = 0.125;
  c.name = "cubeC";
  c.parts = {sim::box_part(Eigen::Vector3d::Constant(kHalfC), {0.2f, 0.3f, 0.85f})};
  c.mass_kg = 0.064;
  return {a, b, c};
}

std::vector<Eigen::Isometry3d> StackThreeTask::sample_poses(Rng& rng,
                                                            const std::string& variant) const {
  const double r = variant == "D0" ? 0.10 : 0.2;
  std::vector<Eigen::Vector2d> p(3);
  bool apart = false;
  while (!apart) {
    for (auto& q : p) q = Eigen::Vector2d(sim::uniform(rng, -r, r), sim::uniform(rng, -r, r));
    apart = (p[0] - p[1]).norm() > 0.1 && (p[0] - p[2]).norm() > 0.1 && (p[1] - p[2]).norm() > 0.1;
  }
  const double half[3] = {kHalfA, kHalfB, kHalfC};
  std::vector<Eigen::Isometry3d> poses;
  for (int i = 0; i < 3; ++i)
    poses.push_back(sim::planar_pose(p[i].x(), p[i].y(), half[i], sim::uniform(rng, -M_PI, M_PI)));
  return poses;
}

bool StackThreeTask::success() const {
  return !grasped("cubeA") && !grasped("cubeC") && touching("cubeA", "cubeB") &&
         touching("cubeC", "cubeA") && body_pose("cubeC").translation().z() - kHalfC > 0.08;
}

std::unique_ptr<Expert> StackThreeTask::make_expert(uint64_t seed) const {
  Rng rng(seed);
  std::vector<sim::Stage> stages;
  auto append = [&](std::vector<sim::Stage> more) {
    for (sim::Stage& s : more) stages.push_back(std::move(s));
  };
  const double drop = sim::uniform(rng, 0.002, 0.006);
  append(
      sim::pick_stages(rng, expert_modes(), "cubeA", M_PI / 2, 0.0, sim::uniform(rng, 0.15, 0.22)));
  append(sim::place_stages(
      rng, "cubeA",
      [drop](const sim::TabletopTask& t) {
        return Eigen::Vector3d(t.body_pose("cubeB").translation() +
                               Eigen::Vector3d(0, 0, kHalfB + kHalfA + drop));
      },
      sim::uniform(rng, 0.04, 0.08), {}, /*final_hold_steps=*/0));
  // The hand must not sweep A off B while it grasps C.
  append(sim::pick_stages(rng, expert_modes(), "cubeC", M_PI / 2, 0.0, sim::uniform(rng, 0.2, 0.25),
                          Eigen::Vector3d::Zero(), 0.0, {"cubeB"}));
  append(sim::place_stages(
      rng, "cubeC",
      [drop](const sim::TabletopTask& t) {
        return Eigen::Vector3d(t.body_pose("cubeA").translation() +
                               Eigen::Vector3d(0, 0, kHalfA + kHalfC + drop));
      },
      sim::uniform(rng, 0.04, 0.08)));
  return std::make_unique<sim::StagedExpert>(std::move(stages));
}

}  // namespace efflow::tasks
