// The Panda in Bullet: simulated links agree with the DH model, the IK reaches poses and
// reports unreachable ones, and the gripper picks up and holds a cube.
#include "efflow/sim/panda.h"

#include <gtest/gtest.h>

#include <chrono>

#include "efflow/sim/controller.h"
#include "efflow/sim/ik.h"
#include "efflow/sim/world.h"

namespace efflow::sim {
namespace {

Eigen::Isometry3d base_pose() {
  Eigen::Isometry3d t = Eigen::Isometry3d::Identity();
  t.translation() = Eigen::Vector3d(-0.56, 0, 0);
  return t;
}

Eigen::Isometry3d top_down(const Eigen::Vector3d& p, double yaw) {
  Eigen::Isometry3d t = Eigen::Isometry3d::Identity();
  t.translation() = p;
  t.linear() = (Eigen::AngleAxisd(yaw, Eigen::Vector3d::UnitZ()) *
                Eigen::AngleAxisd(M_PI, Eigen::Vector3d::UnitX()))
                   .toRotationMatrix();
  return t;
}

void add_table(World& world) {
  BodyPart top;
  top.shape.kind = RenderShape::Kind::kBox;
  top.shape.half_extents = Eigen::Vector3d(0.4, 0.4, 0.025);
  Eigen::Isometry3d pose = Eigen::Isometry3d::Identity();
  pose.translation() = Eigen::Vector3d(0, 0, -0.025);
  world.add_body("table", {top}, 0.0, pose, RenderLayer::kTable);
}

TEST(Panda, SimulatedLinksMatchTheDhModel) {
  World world;
  Panda& panda = world.add_panda(base_pose());
  const PandaModel& model = panda.model();
  for (int trial = 0; trial < 5; ++trial) {
    Eigen::Matrix<double, 9, 1> q = Eigen::Matrix<double, 9, 1>::Zero();
    for (int i = 0; i < 7; ++i)
      q(i) = model.q_min[i] + (model.q_max[i] - model.q_min[i]) * (0.2 + 0.15 * ((trial + i) % 5));
    q(7) = q(8) = 0.02;
    panda.set_joint_state(q, Eigen::Matrix<double, 9, 1>::Zero());
    const Eigen::Isometry3d expected = base_pose() * panda_tcp_pose(model, q.head<7>());
    const Eigen::Isometry3d simulated = panda.tcp_pose();
    EXPECT_LT((expected.translation() - simulated.translation()).norm(), 1e-4) << trial;
    EXPECT_LT((expected.linear() - simulated.linear()).norm(), 1e-4) << trial;
    EXPECT_NEAR(panda.joint_positions()(7), 0.02, 1e-9);
  }
}

TEST(PandaIk, ReachesPosesAndReportsUnreachableOnes) {
  const PandaModel& model = PandaModel::standard();
  PandaIk ik(model);
  double total_ms = 0;
  int solves = 0;
  for (double x : {0.35, 0.55, 0.75})
    for (double y : {-0.25, 0.0, 0.25})
      for (double z : {0.02, 0.15}) {
        const Eigen::Isometry3d target = top_down(Eigen::Vector3d(x, y, z), 0.3);
        const auto start = std::chrono::steady_clock::now();
        const IkResult r = ik.solve(target, model.q_rest);
        total_ms +=
            std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - start)
                .count();
        ++solves;
        EXPECT_TRUE(r.ok) << x << " " << y << " " << z << " err " << r.position_error_m;
        EXPECT_LT(r.position_error_m, 3e-3);
        for (int i = 0; i < 7; ++i) {
          EXPECT_GE(r.q(i), model.q_min[i] - 1e-9);
          EXPECT_LE(r.q(i), model.q_max[i] + 1e-9);
        }
      }
  std::printf("mean IK solve from rest: %.3f ms\n", total_ms / solves);
  const IkResult far = ik.solve(top_down(Eigen::Vector3d(1.5, 0, 0.1), 0), model.q_rest);
  EXPECT_FALSE(far.ok);
  EXPECT_GT(far.position_error_m, 0.3);
}

TEST(Panda, GripperLiftsAndHoldsACube) {
  World world;
  add_table(world);
  world.add_panda(base_pose());
  BodyPart cube;
  cube.shape.kind = RenderShape::Kind::kBox;
  cube.shape.half_extents = Eigen::Vector3d(0.02, 0.02, 0.02);
  Eigen::Isometry3d pose = Eigen::Isometry3d::Identity();
  pose.translation() = Eigen::Vector3d(0.02, -0.03, 0.02);
  const int id = world.add_body("cube", {cube}, 0.064, pose, RenderLayer::kObject);
  ArmController controller(world);
  const Eigen::Vector3d c = pose.translation();
  auto move = [&](const Eigen::Vector3d& p, double gripper, int steps) {
    const Eigen::Vector3d from = world.panda().tcp_pose().translation();
    for (int s = 1; s <= steps; ++s) {
      const double a = static_cast<double>(s) / steps;
      const ControlReport r = controller.apply(top_down(from + a * (p - from), 0.0), gripper);
      EXPECT_TRUE(r.ik_ok);
    }
  };
  move(c + Eigen::Vector3d(0, 0, 0.12), -1, 30);
  move(c, -1, 20);
  move(c, 1, 10);
  move(c + Eigen::Vector3d(0, 0, 0.2), 1, 30);
  move(c + Eigen::Vector3d(0.1, 0.1, 0.2), 1, 20);
  move(c + Eigen::Vector3d(0.1, 0.1, 0.2), 1, 20);
  const Eigen::Vector3d cube_p = world.body_pose(id).translation();
  const Eigen::Vector3d tcp = world.panda().tcp_pose().translation();
  std::printf("cube %.3f %.3f %.3f tcp %.3f %.3f %.3f fingers %.4f %.4f\n", cube_p.x(), cube_p.y(),
              cube_p.z(), tcp.x(), tcp.y(), tcp.z(), world.panda().joint_positions()(7),
              world.panda().joint_positions()(8));
  EXPECT_GT(cube_p.z(), 0.18);
  EXPECT_LT((cube_p - tcp).norm(), 0.02);
  EXPECT_TRUE(
      world.in_contact(world.panda().finger_object(Panda::kLeftFinger), world.body_object(id)));
}

}  // namespace
}  // namespace efflow::sim
