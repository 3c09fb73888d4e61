#include "lift_task.h"

namespace efflow::tasks {

using sim::Stage;

namespace {
constexpr double kHalf = 0.02;
}

LiftTask::LiftTask(sim::ExpertModes expert_modes)
    : TabletopTask({.name = "lift",
                    .variants = {"D0", "D1"},
                    .horizon = 200,
                    .expert_modes = expert_modes}) {}

std::vector<sim::BodySpec> LiftTask::bodies() const {
  sim::BodySpec cube;
  cube.name = "cube";
  cube.parts = {sim::box_part(Eigen::Vector3d(kHalf, kHalf, kHalf), {0.85f, 0.15f, 0.15f})};
  cube.mass_kg = 0.064;
  return {cube};
}

std::vector<Eigen::Isometry3d> LiftTask::sample_poses(Rng& rng, const std::string& variant) const {
  const double r = variant == "D0" ? 0.05 : 0.2;
  return {sim::planar_pose(sim::uniform(rng, -r, r), sim::uniform(rng, -r, r), kHalf,
                           sim::uniform(rng, -M_PI, M_PI))};
}

bool LiftTask::success() const { return body_pose("cube").translation().z() > kHalf + 0.04; }

std::unique_ptr<Expert> LiftTask::make_expert(uint64_t seed) const {
  Rng rng(seed);
  std::vector<Stage> stages =
      sim::pick_stages(rng, expert_modes(), "cube", M_PI / 2, 0.0, sim::uniform(rng, 0.12, 0.2));
  Stage hold = stages.back();
  hold.hold_steps = 1000;
  stages.push_back(hold);
  return std::make_unique<sim::StagedExpert>(std::move(stages));
}

}  // namespace efflow::tasks
