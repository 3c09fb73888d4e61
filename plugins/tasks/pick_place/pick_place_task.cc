#include "pick_place_task.h"

namespace efflow::tasks {

namespace {
constexpr double kCanRadius = 0.025, kCanHalfHeight = 0.04;
const Eigen::Vector3d kBoxHalf(0.02, 0.03, 0.04);
constexpr double kBinInnerHalf = 0.07, kWallHalfThick = 0.005, kWallHalfHeight = 0.025;
constexpr double kFloorHalfThick = 0.005;

sim::BodySpec make_bin(const std::string& name, const Eigen::Vector3f& color) {
  sim::BodySpec bin;
  bin.name = name;
  bin.mass_kg = 0;
  bin.layer = sim::RenderLayer::kFixture;
  bin.observed = true;
  const double outer = kBinInnerHalf + kWallHalfThick;
  bin.parts.push_back(sim::box_part(Eigen::Vector3d(outer, outer, kFloorHalfThick), color,
                                    sim::planar_pose(0, 0, kFloorHalfThick, 0)));
  for (int side = 0; side < 4; ++side) {
    const double a = side * M_PI / 2;
    bin.parts.push_back(sim::box_part(Eigen::Vector3d(kWallHalfThick, outer, kWallHalfHeight),
                                      color,
                                      sim::planar_pose(outer * std::cos(a), outer * std::sin(a),
                                                       2 * kFloorHalfThick + kWallHalfHeight, a)));
  }
  return bin;
}

// Whether an object at `p` is so close to a bin that the open fingers (reaching 5.6 cm from the
// grasp point) could come down on its wall: closer than 7 cm to the bin's outer square.
bool beside_a_bin(const Eigen::Vector2d& p, const Eigen::Vector2d& bin_a,
                  const Eigen::Vector2d& bin_b) {
  constexpr double kKeepOff = kBinInnerHalf + 2 * kWallHalfThick + 0.07;
  return (p - bin_a).cwiseAbs().maxCoeff() < kKeepOff ||
         (p - bin_b).cwiseAbs().maxCoeff() < kKeepOff;
}

}  // namespace

PickPlaceTask::PickPlaceTask(sim::ExpertModes expert_modes)
    : TabletopTask({.name = "pick_place",
                    .variants = {"D0", "D1"},
                    .horizon = 600,
                    .expert_modes = expert_modes}) {}

std::vector<sim::BodySpec> PickPlaceTask::bodies() const {
  sim::BodySpec can, box;
  can.name = "can";
  can.parts = {sim::cylinder_part(kCanRadius, kCanHalfHeight, {0.8f, 0.2f, 0.2f})};
  can.mass_kg = 0.1;
  box.name = "box";
  box.parts = {sim::box_part(kBoxHalf, {0.9f, 0.85f, 0.3f})};
  box.mass_kg = 0.1;
  return {can, box, make_bin("bin_can", {0.3f, 0.3f, 0.7f}),
          make_bin("bin_box", {0.3f, 0.6f, 0.4f})};
}

std::vector<Eigen::Isometry3d> PickPlaceTask::sample_poses(Rng& rng,
                                                           const std::string& variant) const {
  Eigen::Vector2d can, box, bin_can(0.15, 0.15), bin_box(0.15, -0.15);
  const bool wide = variant == "D1";
  do {
    const double x0 = wide ? -0.22 : -0.15, x1 = wide ? 0.02 : -0.05;
    const double yr = wide ? 0.25 : 0.12;
    can = Eigen::Vector2d(sim::uniform(rng, x0, x1), sim::uniform(rng, -yr, yr));
    box = Eigen::Vector2d(sim::uniform(rng, x0, x1), sim::uniform(rng, -yr, yr));
    if (wide) {
      bin_can = Eigen::Vector2d(sim::uniform(rng, 0.12, 0.2), sim::uniform(rng, 0.1, 0.22));
      bin_box = Eigen::Vector2d(sim::uniform(rng, 0.12, 0.2), sim::uniform(rng, -0.22, -0.1));
    }
  } while ((can - box).norm() < 0.1 || beside_a_bin(can, bin_can, bin_box) ||
           beside_a_bin(box, bin_can, bin_box));
  return {sim::planar_pose(can.x(), can.y(), kCanHalfHeight, sim::uniform(rng, -M_PI, M_PI)),
          sim::planar_pose(box.x(), box.y(), kBoxHalf.z(), sim::uniform(rng, -M_PI, M_PI)),
          sim::planar_pose(bin_can.x(), bin_can.y(), 0, 0),
          sim::planar_pose(bin_box.x(), bin_box.y(), 0, 0)};
}

bool PickPlaceTask::success() const {
  auto inside = [&](const std::string& object, const std::string& bin) {
    const Eigen::Vector3d p = body_pose(bin).inverse() * body_pose(object).translation();
    return std::abs(p.x()) < kBinInnerHalf && std::abs(p.y()) < kBinInnerHalf &&
           p.z() < 2 * kFloorHalfThick + 2 * kWallHalfHeight && !grasped(object);
  };
  return inside("can", "bin_can") && inside("box", "bin_box");
}

std::unique_ptr<Expert> PickPlaceTask::make_expert(uint64_t seed) const {
  Rng rng(seed);
  std::vector<sim::Stage> stages;
  auto append = [&](std::vector<sim::Stage> more) {
    for (sim::Stage& s : more) stages.push_back(std::move(s));
  };
  auto into = [](const std::string& bin, double half_height) {
    return [bin, half_height](const sim::TabletopTask& t) {
      return Eigen::Vector3d(t.body_pose(bin).translation() +
                             Eigen::Vector3d(0, 0, 2 * kFloorHalfThick + half_height + 0.02));
    };
  };
  const double clearance = sim::uniform(rng, 0.07, 0.1);
  append(sim::pick_stages(rng, expert_modes(), "can", M_PI / 2, 0.0, sim::uniform(rng, 0.2, 0.25)));
  append(sim::place_stages(rng, "can", into("bin_can", kCanHalfHeight), clearance, {},
                           /*final_hold_steps=*/0));
  // Fingers close across the box's narrow side.
  append(sim::pick_stages(rng, expert_modes(), "box", M_PI, 0.0, sim::uniform(rng, 0.2, 0.25),
                          Eigen::Vector3d::Zero(), M_PI / 2));
  append(sim::place_stages(rng, "box", into("bin_box", kBoxHalf.z()), clearance));
  return std::make_unique<sim::StagedExpert>(std::move(stages));
}

}  // namespace efflow::tasks
