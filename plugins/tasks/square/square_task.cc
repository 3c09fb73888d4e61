#include "square_task.h"

namespace efflow::tasks {

namespace {
constexpr double kNutOuterHalf = 0.04375, kNutHoleHalf = 0.02275, kNutHalfThick = 0.01;
constexpr double kPegHalf = 0.016, kPegHalfHeight = 0.1;
constexpr double kHandleLength = 0.06, kHandleHalfWidth = 0.01;
// Grasp point on the handle, in the nut's frame.
const Eigen::Vector3d kHandleGrasp(kNutOuterHalf + 0.035, 0, 0);
}  // namespace

SquareTask::SquareTask(sim::ExpertModes expert_modes)
    : TabletopTask({.name = "square",
                    .variants = {"D0", "D1", "D2"},
                    .horizon = 400,
                    .expert_modes = expert_modes}) {}

std::vector<sim::BodySpec> SquareTask::bodies() const {
  const Eigen::Vector3f nut_color(0.8f, 0.65f, 0.2f);
  sim::BodySpec nut;
  nut.name = "nut";
  // The ring as four bars around the hole, and the handle along +x.
  const double bar_half_w = 0.5 * (kNutOuterHalf - kNutHoleHalf);
  const double bar_centre = kNutHoleHalf + bar_half_w;
  for (int side = 0; side < 4; ++side) {
    const double a = side * M_PI / 2;
    Eigen::Isometry3d local =
        sim::planar_pose(bar_centre * std::cos(a), bar_centre * std::sin(a), 0, a);
    nut.parts.push_back(
        sim::box_part(Eigen::Vector3d(bar_half_w, kNutOuterHalf, kNutHalfThick), nut_color, local));
  }
  nut.parts.push_back(
      sim::box_part(Eigen::Vector3d(0.5 * kHandleLength, kHandleHalfWidth, kNutHalfThick),
                    nut_color, sim::planar_pose(kNutOuterHalf + 0.5 * kHandleLength, 0, 0, 0)));
  nut.mass_kg = 0.06;
  sim::BodySpec peg;
  peg.name = "peg";
  peg.parts = {
      sim::box_part(Eigen::Vector3d(kPegHalf, kPegHalf, kPegHalfHeight), {0.45f, 0.45f, 0.5f})};
  peg.mass_kg = 0;
  peg.layer = sim::RenderLayer::kFixture;
  return {nut, peg};
}

std::vector<Eigen::Isometry3d> SquareTask::sample_poses(Rng& rng,
                                                        const std::string& variant) const {
  Eigen::Vector2d nut, peg(0.1, 0.12);
  double peg_yaw = 0;
  do {
    if (variant == "D0") {
      nut = Eigen::Vector2d(sim::uniform(rng, -0.1, -0.04), sim::uniform(rng, -0.15, -0.09));
    } else {
      nut = Eigen::Vector2d(sim::uniform(rng, -0.115, 0.115), sim::uniform(rng, -0.255, 0.255));
      peg = Eigen::Vector2d(sim::uniform(rng, -0.1, 0.15), sim::uniform(rng, -0.2, 0.2));
      if (variant == "D2") peg_yaw = sim::uniform(rng, -M_PI, M_PI);
    }
  } while ((nut - peg).norm() < 0.2);
  return {sim::planar_pose(nut.x(), nut.y(), kNutHalfThick, sim::uniform(rng, -M_PI, M_PI)),
          sim::planar_pose(peg.x(), peg.y(), kPegHalfHeight, peg_yaw)};
}

bool SquareTask::success() const {
  const Eigen::Vector3d nut = body_pose("nut").translation();
  const Eigen::Vector3d peg = body_pose("peg").translation();
  return std::abs(nut.x() - peg.x()) < 0.03 && std::abs(nut.y() - peg.y()) < 0.03 &&
         nut.z() < 0.05 && !grasped("nut") && gripper_opening_m() > 0.02;
}

std::unique_ptr<Expert> SquareTask::make_expert(uint64_t seed) const {
  Rng rng(seed);
  std::vector<sim::Stage> stages = sim::pick_stages(rng, expert_modes(), "nut", M_PI, 0.004,
                                                    sim::uniform(rng, 0.25, 0.28), kHandleGrasp);
  sim::PlaceYaw yaw;
  yaw.goal_yaw = [](const sim::TabletopTask& t) { return sim::yaw_of(t.body_pose("peg")); };
  yaw.yaw_period = M_PI / 2;
  const double release_z = sim::uniform(rng, 0.03, 0.05);
  auto goal = [release_z](const sim::TabletopTask& t) {
    Eigen::Vector3d g = t.body_pose("peg").translation();
    g.z() = release_z;
    return g;
  };
  for (sim::Stage& s : sim::place_stages(rng, "nut", goal, 2 * kPegHalfHeight + 0.02, yaw))
    stages.push_back(std::move(s));
  return std::make_unique<sim::StagedExpert>(std::move(stages));
}

}  // namespace efflow::tasks
