#include "stack_task.h"

namespace efflow::tasks {

namespace {
constexpr double kHalfA = 0.02, kHalfB = 0.025;
}

StackTask::StackTask(sim::ExpertModes expert_modes)
    : TabletopTask({.name = "stack",
                    .variants = {"D0", "D1"},
                    .horizon = 300,
                    .expert_modes = expert_modes}) {}

std::vector<sim::BodySpec> StackTask::bodies() const {
  sim::BodySpec a, b;
  a.name = "cubeA";
  a.parts = {sim::box_part(Eigen::Vector3d::Constant(kHalfA), {0.85f, 0.15f, 0.15f})};
  a.mass_kg = 0.064;
  b.name = "cubeB";
  b.parts = {sim::box_part(Eigen::Vector3d::Constant(kHalfB), {0.15f, 0.7f, 0.2f})};
  b.mass_kg = 0.125;
  return {a, b};
}

std::vector<Eigen::Isometry3d> StackTask::sample_poses(Rng& rng, const std::string& variant) const {
  const double r = variant == "D0" ? 0.08 : 0.2;
  Eigen::Vector2d pa, pb;
  do {
    pa = Eigen::Vector2d(sim::uniform(rng, -r, r), sim::uniform(rng, -r, r));
    pb = Eigen::Vector2d(sim::uniform(rng, -r, r), sim::uniform(rng, -r, r));
  } while ((pa - pb).norm() < 0.1);
  return {sim::planar_pose(pa.x(), pa.y(), kHalfA, sim::uniform(rng, -M_PI, M_PI)),
          sim::planar_pose(pb.x(), pb.y(), kHalfB, sim::uniform(rng, -M_PI, M_PI))};
}

bool StackTask::success() const {
  return !grasped("cubeA") && body_pose("cubeA").translation().z() > kHalfA + 0.04 &&
         touching("cubeA", "cubeB");
}

std::unique_ptr<Expert> StackTask::make_expert(uint64_t seed) const {
  Rng rng(seed);
  std::vector<sim::Stage> stages =
      sim::pick_stages(rng, expert_modes(), "cubeA", M_PI / 2, 0.0, sim::uniform(rng, 0.15, 0.22));
  const double drop = sim::uniform(rng, 0.002, 0.006);
  auto goal = [drop](const sim::TabletopTask& t) {
    return Eigen::Vector3d(t.body_pose("cubeB").translation() +
                           Eigen::Vector3d(0, 0, kHalfB + kHalfA + drop));
  };
  for (sim::Stage& s : sim::place_stages(rng, "cubeA", goal, sim::uniform(rng, 0.04, 0.08)))
    stages.push_back(std::move(s));
  return std::make_unique<sim::StagedExpert>(std::move(stages));
}

}  // namespace efflow::tasks
