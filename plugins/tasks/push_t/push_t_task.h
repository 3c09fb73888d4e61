// Push-T (Diffusion Policy) on the Panda: a T block on the table is pushed by a round pusher
// fixed to the closed hand until it covers a T-shaped goal region. Units follow Diffusion
// Policy's 512-unit workspace at 1 mm per unit: bar 120 x 30 mm, stem 30 x 90 mm, pusher
// radius 15 mm; the block is 20 mm high.
//
// Success: coverage = area(goal T intersect block T) / area(T) > 0.95; reward is
// clip(coverage / 0.95, 0, 1) (evaluation keeps the best reward of an episode).
// D0: Diffusion Policy's task: goal at the origin turned by pi/4, block anywhere in +-0.15 m
// with any heading. D1: the goal is placed at random too (+-0.05 m, any heading); it is a
// collision-free body, so its pose is in the state and in goal_pos / goal_quat.
// The pusher starts low beside the block at a random place (turned with the scene); the
// bird's-eye view shows it. Extra observations: tblock_keypoints [9, 2] (Diffusion Policy's low-dim
// state: the eight corners of the T outline and its centre of mass, world xy) and robot0_pusher_pos
// (tip centre).
#pragma once

#include "efflow/sim/planar_geometry.h"
#include "efflow/sim/tabletop_task.h"

namespace efflow::tasks {

// The T in its own frame: origin at the centre of mass, stem along -y.
struct TBlock {
  static constexpr double kBarHalfLength = 0.06, kBarHalfWidth = 0.015;
  static constexpr double kStemHalfWidth = 0.015, kStemHalfLength = 0.045;
  static constexpr double kHalfHeight = 0.01;
  // Bar centre above the centre of mass: area-weighted balance of bar and stem.
  static constexpr double kBarCentreY =
      (4 * kStemHalfWidth * kStemHalfLength) * (kBarHalfWidth + kStemHalfLength) /
      (4 * kStemHalfWidth * kStemHalfLength + 4 * kBarHalfLength * kBarHalfWidth);
  static constexpr double kStemCentreY = kBarCentreY - kBarHalfWidth - kStemHalfLength;
  static sim::RectUnion shape();
  // The eight corners of the outline (counter-clockwise from the bar's top left) and the
  // centre of mass.
  static std::vector<Eigen::Vector2d> keypoints();
};

class PushTTask : public sim::TabletopTask {
 public:
  PushTTask();
  bool success() const override;
  double reward() const override;
  // The block's distance from the goal pose: position (mm) and heading (degrees, 0..180).
  std::vector<std::pair<std::string, double>> goal_errors() const override;
  ObservationDict observe(bool with_images) const override;
  std::map<std::string, ObservationSymmetry> observation_symmetry() const override;
  std::unique_ptr<Expert> make_expert(uint64_t seed) const override;

  // Fraction of the goal T covered by the block (0..1).
  double coverage() const;
  sim::Pose2 block_pose() const;
  sim::Pose2 goal_pose() const;
  // The pusher's tip centre (world frame).
  Eigen::Vector3d pusher_tip() const;

  static constexpr double kSuccessCoverage = 0.95;
  // Pusher tip height while pushing: its collision sphere (see Panda) is then centred 17 mm up,
  // below the block's top, so it meets the block's sides at its full radius.
  static constexpr double kPushingTipZ = 0.002;
  static constexpr double kGoalYaw = M_PI / 4;

 protected:
  std::vector<sim::BodySpec> bodies() const override;
  std::vector<Eigen::Isometry3d> sample_poses(Rng& rng, const std::string& variant) const override;
  // The pusher starts low, anywhere in +-0.2 m clear of the block (Diffusion Policy's reset).
  std::optional<Eigen::Vector3d> initial_tool_position(
      Rng& rng, const std::string& variant,
      const std::vector<Eigen::Isometry3d>& poses) const override;
};

}  // namespace efflow::tasks
