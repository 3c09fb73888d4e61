// Push-T: coverage by polygon intersection against closed forms, the quasi-static pushing model
// of its expert, the pusher's contact with the block, and the rotated reset of what push_t adds
// (goal, keypoints, the pusher's start).
#include <gtest/gtest.h>

#include <optional>

#include "efflow/sim/panda.h"
#include "efflow/sim/staged_expert.h"
#include "plugins/tasks/push_t/push_t_expert.h"
#include "plugins/tasks/push_t/push_t_task.h"
#include "task_test_util.h"

namespace efflow::tasks {
namespace {

TEST(PlanarGeometry, AreasAndDistancesMatchClosedForms) {
  const std::vector<Eigen::Vector2d> square{{0, 0}, {1, 0}, {1, 1}, {0, 1}};
  EXPECT_NEAR(sim::convex_polygon_area(square), 1.0, 1e-12);
  // Two 0.1 m squares, one shifted by (0.03, 0.04): overlap 0.07 x 0.06.
  sim::RectUnion box{{{{0, 0}, {0.05, 0.05}}}};
  EXPECT_NEAR(sim::intersection_area(box, {{0, 0}, 0}, {{0.03, 0.04}, 0}), 0.07 * 0.06, 1e-9);
  // A square turned by 45 degrees inside itself: the regular octagon of area 2(sqrt2 - 1) a^2.
  EXPECT_NEAR(sim::intersection_area(box, {{0, 0}, 0}, {{0, 0}, M_PI / 4}),
              2 * (std::sqrt(2.0) - 1) * 0.01, 1e-8);
  EXPECT_EQ(sim::intersection_area(box, {{0, 0}, 0}, {{0.2, 0}, 0.3}), 0.0);
  EXPECT_NEAR(sim::distance_to(box, {{0.1, 0}, M_PI / 2}, {0.1, 0.08}), 0.03, 1e-12);
  EXPECT_EQ(sim::distance_to(box, {{0.1, 0}, 0.4}, {0.11, 0.01}), 0.0);
}

TEST(PushT, CoverageIsTheAreaFractionOfTheGoalCovered) {
  PushTTask task;
  task.reset(0, "D0", 0.0);
  const sim::RectUnion t = TBlock::shape();
  EXPECT_NEAR(t.area(), 0.12 * 0.03 + 0.03 * 0.09, 1e-12);
  const sim::Pose2 goal = task.goal_pose();
  EXPECT_NEAR(goal.yaw, PushTTask::kGoalYaw, 1e-6);
  EXPECT_NEAR(sim::intersection_area(t, goal, goal) / t.area(), 1.0, 1e-6);
  // Slid by d along the bar: the bar loses 0.03 d, the stem 0.09 d (d below the stem width).
  for (double d : {0.002, 0.01, 0.025}) {
    sim::Pose2 moved = goal;
    moved.position += Eigen::Rotation2Dd(goal.yaw) * Eigen::Vector2d(d, 0);
    EXPECT_NEAR(sim::intersection_area(t, goal, moved) / t.area(), 1 - 0.12 * d / t.area(), 1e-5)
        << d;
  }
  // The task's own coverage, reward and success of its reset state.
  EXPECT_LE(task.coverage(), 0.5);
  EXPECT_NEAR(task.reward(), std::clamp(task.coverage() / 0.95, 0.0, 1.0), 1e-12);
  EXPECT_FALSE(task.success());
}

// goal_errors is the block's planar distance from the goal pose: at a reset, against the poses
// themselves, and at the expert's success, within what 95% coverage allows (a slide of d along
// the bar alone uncovers 0.12 d / 0.0063 of the T, so 5% is at most 2.6 mm of pure slide).
TEST(PushT, GoalErrorsAreTheBlocksDistanceFromTheGoal) {
  PushTTask task;
  for (uint64_t seed : {1, 2, 3}) {
    task.reset(seed, "D1", 0.0);
    const sim::Pose2 block = task.block_pose(), goal = task.goal_pose();
    const auto errors = task.goal_errors();
    ASSERT_EQ(errors.size(), 2u);
    EXPECT_EQ(errors[0].first, "position_mm");
    EXPECT_NEAR(errors[0].second, 1000 * (block.position - goal.position).norm(), 1e-9);
    EXPECT_EQ(errors[1].first, "heading_deg");
    double turn = std::fmod(std::abs(block.yaw - goal.yaw), 2 * M_PI);
    turn = std::min(turn, 2 * M_PI - turn);
    EXPECT_NEAR(errors[1].second, turn * 180 / M_PI, 1e-9);
    EXPECT_GE(errors[1].second, 0.0);
    EXPECT_LE(errors[1].second, 180.0);

    ASSERT_TRUE(sim::testing::run_expert(task, seed, "D1").success) << seed;
    const auto done = task.goal_errors();
    EXPECT_LT(done[0].second, 10.0) << seed;
    EXPECT_LT(done[1].second, 5.0) << seed;
  }
}

TEST(PushT, KeypointsAreTheOutlineCornersAndTheCentreOfMass) {
  const std::vector<Eigen::Vector2d> k = TBlock::keypoints();
  ASSERT_EQ(k.size(), 9u);
  EXPECT_EQ(k[8], Eigen::Vector2d::Zero());
  // The centre of mass is the origin: the area-weighted centres of bar and stem cancel.
  const sim::RectUnion t = TBlock::shape();
  double moment = 0;
  for (const sim::Rect2& r : t.rects) moment += 4 * r.half_extents.prod() * r.centre.y();
  EXPECT_NEAR(moment, 0.0, 1e-15);
  // The outline's shoelace area is the T's area (corners in counter-clockwise order).
  double twice = 0;
  for (int i = 0; i < 8; ++i)
    twice += k[i].x() * k[(i + 1) % 8].y() - k[i].y() * k[(i + 1) % 8].x();
  EXPECT_NEAR(0.5 * twice, t.area(), 1e-12);
}

TEST(QuasiStaticPush, ThroughTheCentreOfMassTranslatesAtThePusherSpeed) {
  const PlanarTwist t = quasi_static_push({0, -0.05}, {0, 1}, {0, 1}, 0.04, 0.5);
  EXPECT_TRUE(t.sticking);
  EXPECT_NEAR(t.linear.x(), 0, 1e-12);
  EXPECT_NEAR(t.linear.y(), 1, 1e-12);
  EXPECT_NEAR(t.angular, 0, 1e-12);
}

TEST(QuasiStaticPush, OffCentrePushesTurnTheBlockAndTheContactMovesWithThePusher) {
  const double c = 0.04;
  const Eigen::Vector2d contact(0.03, -0.05), inward(0, 1), v(0, 1);
  const PlanarTwist t = quasi_static_push(contact, inward, v, c, 0.5);
  ASSERT_TRUE(t.sticking);
  EXPECT_GT(t.angular, 0);  // pushed up to the right of the centre: counter-clockwise
  // Sticking: the contact point's velocity equals the pusher's.
  const Eigen::Vector2d point(t.linear.x() - t.angular * contact.y(),
                              t.linear.y() + t.angular * contact.x());
  EXPECT_NEAR((point - v).norm(), 0, 1e-12);
  // The twist is normal to the ellipsoidal limit surface: force parallel to the linear velocity
  // and moment = c^2 * angular velocity, with the moment of that force about the centre.
  const double moment = contact.x() * t.linear.y() - contact.y() * t.linear.x();
  EXPECT_NEAR(moment, c * c * t.angular, 1e-12);
}

TEST(QuasiStaticPush, OutsideTheFrictionConeTheContactSlides) {
  const double mu = 0.3;
  const Eigen::Vector2d contact(0, -0.05), inward(0, 1);
  const Eigen::Vector2d v = Eigen::Rotation2Dd(0.8) * inward;  // 0.8 rad > atan(0.3)
  const PlanarTwist t = quasi_static_push(contact, inward, v, 0.04, mu);
  EXPECT_FALSE(t.sticking);
  // The force lies on the edge of the cone; the contact keeps up with the pusher along the
  // normal and slips along the edge.
  EXPECT_NEAR(std::atan2(std::abs(t.linear.x()), t.linear.y()), std::atan(mu), 1e-12);
  const Eigen::Vector2d point(t.linear.x() - t.angular * contact.y(),
                              t.linear.y() + t.angular * contact.x());
  EXPECT_NEAR(point.dot(inward), v.dot(inward), 1e-12);
  EXPECT_GT(std::abs((point - v).x()), 0.1);
}

TEST(QuasiStaticPush, LimitSurfaceRatioOfASquareIsItsMeanRadius) {
  // Mean distance from the centre of a square of side a: a (sqrt2 + ln(1 + sqrt2)) / 6.
  const sim::RectUnion square{{{{0, 0}, {0.05, 0.05}}}};
  EXPECT_NEAR(limit_surface_ratio(square), 0.1 * (std::sqrt(2.0) + std::log1p(std::sqrt(2.0))) / 6,
              1e-5);
}

// The pusher meets the block where the geometry says, from any side: a guard on the contact
// model (Bullet's cylinder-box contacts were millimetres off; the pusher collides as a sphere).
TEST(PushT, PusherTouchesTheBlockWhereTheGeometrySays) {
  PushTTask task;
  for (const double heading : {0.0, 0.9, 2.2}) {
    task.reset(1, "D0", 0.0);
    const sim::Pose2 block = task.block_pose();
    // Towards the stem's bottom, the bar's end and the bar's top, from 4 cm away.
    for (const auto& [point, inward] :
         {std::pair{Eigen::Vector2d(0.004, TBlock::kStemCentreY - TBlock::kStemHalfLength),
                    Eigen::Vector2d(0, 1)},
          std::pair{Eigen::Vector2d(TBlock::kBarHalfLength, 0.02), Eigen::Vector2d(-1, 0)},
          std::pair{Eigen::Vector2d(-0.03, TBlock::kBarCentreY + TBlock::kBarHalfWidth),
                    Eigen::Vector2d(0, -1)}}) {
      SCOPED_TRACE("heading " + std::to_string(heading));
      task.reset(1, "D0", 0.0);
      sim::BodyState at;
      at.position = Eigen::Vector3d(block.position.x(), block.position.y(), TBlock::kHalfHeight);
      at.orientation = Eigen::AngleAxisd(heading, Eigen::Vector3d::UnitZ());
      const sim::Pose2 pose{block.position, heading};
      const Eigen::Vector2d dir = Eigen::Rotation2Dd(heading) * inward;
      const Eigen::Vector2d start = pose.apply(point) - dir * (sim::Panda::kPusherRadiusM + 0.04);
      auto command = [&](const Eigen::Vector2d& xy, double tip_z) {
        std::vector<double> action(7);
        const Eigen::Vector3d tcp(xy.x(), xy.y(), tip_z + sim::Panda::kPusherTipBelowTcpM);
        sim::pose_to_action(sim::top_down_pose(tcp, sim::rest_tool_yaw()), 1.0, action.data());
        task.step(action);
      };
      // Lift, go above the start, put the block there, come down, then push 0.5 mm a step.
      for (int k = 0; k < 40; ++k) command(start, 0.06);
      task.world().set_body_state(task.body("tblock"), at);
      for (int k = 0; k < 20; ++k) command(start, PushTTask::kPushingTipZ);
      std::optional<double> gap_when_moved;
      for (int k = 1; k <= 120 && !gap_when_moved; ++k) {
        command(start + dir * (0.0005 * k), PushTTask::kPushingTipZ);
        if ((task.block_pose().position - pose.position).norm() > 2e-4)
          gap_when_moved = sim::distance_to(TBlock::shape(), pose, task.pusher_tip().head<2>()) -
                           sim::Panda::kPusherRadiusM;
      }
      // The block starts to move when the pusher's surface reaches it (within 1 mm).
      ASSERT_TRUE(gap_when_moved) << "the block never moved";
      EXPECT_NEAR(*gap_when_moved, 0.0, 1e-3);
    }
  }
}

TEST(PushT, RotatedResetTurnsGoalKeypointsAndThePusherStart) {
  PushTTask task;
  const double angle = 0.7;
  task.reset(5, "D1", 0.0);
  const ObservationDict plain = task.observe(false);
  task.reset(5, "D1", angle);
  const ObservationDict turned = task.observe(false);
  const Eigen::Rotation2Dd r(angle);
  auto xy = [](const ObservationArray& a, int i) {
    return Eigen::Vector2d(a.f32[2 * i], a.f32[2 * i + 1]);
  };
  ASSERT_EQ(plain.at("tblock_keypoints").shape, (Shape{9, 2}));
  for (int i = 0; i < 9; ++i)
    EXPECT_LT(
        (r * xy(plain.at("tblock_keypoints"), i) - xy(turned.at("tblock_keypoints"), i)).norm(),
        1e-5);
  for (const std::string key : {"goal_pos", "robot0_pusher_pos"}) {
    const auto& p = plain.at(key).f32;
    const auto& q = turned.at(key).f32;
    // The pusher starts where IK puts it (within 1 mm of the turned target).
    EXPECT_LT((r * Eigen::Vector2d(p[0], p[1]) - Eigen::Vector2d(q[0], q[1])).norm(),
              key == "goal_pos" ? 1e-6 : 1e-3)
        << key;
  }
  EXPECT_NEAR(plain.at("robot0_pusher_pos").f32[2], PushTTask::kPushingTipZ, 2e-3);
}

}  // namespace
}  // namespace efflow::tasks
