#include "push_t_task.h"

#include <algorithm>
#include <cmath>

#include "efflow/sim/panda.h"
#include "push_t_expert.h"

namespace efflow::tasks {

namespace {
constexpr double kGoalHalfHeight = 0.0003;  // a flat region drawn on the table
const Eigen::Vector3f kBlockColor(0.45f, 0.55f, 0.65f), kGoalColor(0.3f, 0.75f, 0.35f);

sim::Pose2 planar(const Eigen::Isometry3d& pose) {
  return {pose.translation().head<2>(), sim::yaw_of(pose)};
}

// The T as two boxes (bar and stem) of the given half height, centred on the body's origin.
std::vector<sim::BodyPart> t_parts(double half_height, const Eigen::Vector3f& color, bool collide) {
  std::vector<sim::BodyPart> parts;
  for (const sim::Rect2& r : TBlock::shape().rects) {
    sim::BodyPart part =
        sim::box_part(Eigen::Vector3d(r.half_extents.x(), r.half_extents.y(), half_height), color,
                      sim::planar_pose(r.centre.x(), r.centre.y(), 0, 0));
    part.collide = collide;
    parts.push_back(part);
  }
  return parts;
}
}  // namespace

sim::RectUnion TBlock::shape() {
  return {{{{0, kBarCentreY}, {kBarHalfLength, kBarHalfWidth}},
           {{0, kStemCentreY}, {kStemHalfWidth, kStemHalfLength}}}};
}

std::vector<Eigen::Vector2d> TBlock::keypoints() {
  const double top = kBarCentreY + kBarHalfWidth, under = kBarCentreY - kBarHalfWidth;
  const double bottom = kStemCentreY - kStemHalfLength;
  return {{-kBarHalfLength, top},    {-kBarHalfLength, under}, {-kStemHalfWidth, under},
          {-kStemHalfWidth, bottom}, {kStemHalfWidth, bottom}, {kStemHalfWidth, under},
          {kBarHalfLength, under},   {kBarHalfLength, top},    {0, 0}};
}

PushTTask::PushTTask() : TabletopTask({"push_t", {"D0", "D1"}, 600, 84, sim::PandaTool::kPusher}) {}

std::vector<sim::BodySpec> PushTTask::bodies() const {
  sim::BodySpec block;
  block.name = "tblock";
  block.parts = t_parts(TBlock::kHalfHeight, kBlockColor, true);
  block.mass_kg = 0.1;
  block.friction = 0.5;
  sim::BodySpec goal;
  goal.name = "goal";
  goal.parts = t_parts(kGoalHalfHeight, kGoalColor, false);
  goal.mass_kg = 0;
  goal.layer = sim::RenderLayer::kMarker;
  return {block, goal};
}

std::vector<Eigen::Isometry3d> PushTTask::sample_poses(Rng& rng, const std::string& variant) const {
  sim::Pose2 goal{{0, 0}, kGoalYaw};
  if (variant == "D1")
    goal = {{sim::uniform(rng, -0.05, 0.05), sim::uniform(rng, -0.05, 0.05)},
            sim::uniform(rng, -M_PI, M_PI)};
  const sim::RectUnion t = TBlock::shape();
  sim::Pose2 block;
  do {  // not already half way there
    block = {{sim::uniform(rng, -0.15, 0.15), sim::uniform(rng, -0.15, 0.15)},
             sim::uniform(rng, -M_PI, M_PI)};
  } while (sim::intersection_area(t, block, goal) > 0.5 * t.area());
  return {sim::planar_pose(block.position.x(), block.position.y(), TBlock::kHalfHeight, block.yaw),
          sim::planar_pose(goal.position.x(), goal.position.y(), kGoalHalfHeight, goal.yaw)};
}

std::optional<Eigen::Vector3d> PushTTask::initial_tool_position(
    Rng& rng, const std::string&, const std::vector<Eigen::Isometry3d>& poses) const {
  const sim::Pose2 block = planar(poses[0]);
  Eigen::Vector2d tip;
  do {
    tip = Eigen::Vector2d(sim::uniform(rng, -0.2, 0.2), sim::uniform(rng, -0.2, 0.2));
  } while (sim::distance_to(TBlock::shape(), block, tip) < sim::Panda::kPusherRadiusM + 0.01);
  return Eigen::Vector3d(tip.x(), tip.y(), kPushingTipZ + sim::Panda::kPusherTipBelowTcpM);
}

sim::Pose2 PushTTask::block_pose() const { return planar(body_pose("tblock")); }
sim::Pose2 PushTTask::goal_pose() const { return planar(body_pose("goal")); }

double PushTTask::coverage() const {
  const sim::RectUnion t = TBlock::shape();
  return sim::intersection_area(t, block_pose(), goal_pose()) / t.area();
}

bool PushTTask::success() const { return coverage() > kSuccessCoverage; }

double PushTTask::reward() const { return std::clamp(coverage() / kSuccessCoverage, 0.0, 1.0); }

std::vector<std::pair<std::string, double>> PushTTask::goal_errors() const {
  const sim::Pose2 block = block_pose(), goal = goal_pose();
  // The T has no rotational symmetry: the heading error is the plain angle between the two.
  const double heading = std::abs(std::remainder(block.yaw - goal.yaw, 2 * M_PI));
  return {{"position_mm", 1000.0 * (block.position - goal.position).norm()},
          {"heading_deg", heading * 180.0 / M_PI}};
}

Eigen::Vector3d PushTTask::pusher_tip() const {
  const Eigen::Isometry3d tcp = tcp_pose();
  return tcp * Eigen::Vector3d(0, 0, sim::Panda::kPusherTipBelowTcpM);
}

ObservationDict PushTTask::observe(bool with_images) const {
  ObservationDict obs = TabletopTask::observe(with_images);
  const sim::Pose2 block = block_pose();
  ObservationArray keypoints;
  keypoints.shape = {9, 2};
  for (const Eigen::Vector2d& k : TBlock::keypoints()) {
    const Eigen::Vector2d p = block.apply(k);
    keypoints.f32.push_back(static_cast<float>(p.x()));
    keypoints.f32.push_back(static_cast<float>(p.y()));
  }
  obs["tblock_keypoints"] = std::move(keypoints);
  const Eigen::Vector3d tip = pusher_tip();
  ObservationArray pusher;
  pusher.shape = {3};
  pusher.f32 = {static_cast<float>(tip.x()), static_cast<float>(tip.y()),
                static_cast<float>(tip.z())};
  obs["robot0_pusher_pos"] = std::move(pusher);
  return obs;
}

std::map<std::string, ObservationSymmetry> PushTTask::observation_symmetry() const {
  std::map<std::string, ObservationSymmetry> out = TabletopTask::observation_symmetry();
  out["tblock_keypoints"] = ObservationSymmetry::kPlanarPoints;
  out["robot0_pusher_pos"] = ObservationSymmetry::kPosition;
  return out;
}

std::unique_ptr<Expert> PushTTask::make_expert(uint64_t seed) const {
  return std::make_unique<PushTExpert>(seed);
}

}  // namespace efflow::tasks
