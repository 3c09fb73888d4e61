// EquiConditionalUnet1D and the robot action layout.
#include "efflow/equi/unet1d.h"

#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <cmath>
#include <cstdio>

#include "efflow/equi/check.h"
#include "efflow/tensor/ops.h"

namespace efflow::equi {
namespace {

TEST(ActionFieldLayout, MatchesRotatingThePose) {
  CyclicGroup c8(8);
  const ActionFieldLayout layout = ActionFieldLayout::robot_pose_action(c8);
  EXPECT_EQ(layout.type.name(), "C8[4 irrep1 + 2 trivial]");
  // A pose: position p, rotation R (about an arbitrary axis), gripper w.
  const double a = 0.7, b = -0.4;
  Eigen::Matrix3d r = (Eigen::AngleAxisd(a, Eigen::Vector3d(1, 2, 3).normalized()) *
                       Eigen::AngleAxisd(b, Eigen::Vector3d::UnitX()))
                          .toRotationMatrix();
  const Eigen::Vector3d p(0.3, -0.2, 0.9);
  auto action_of = [](const Eigen::Vector3d& pos, const Eigen::Matrix3d& rot) {
    return std::vector<double>{pos(0),    pos(1),    pos(2),    rot(0, 0), rot(0, 1),
                               rot(0, 2), rot(1, 0), rot(1, 1), rot(1, 2), 0.04};
  };
  for (int g = 0; g < 8; ++g) {
    const Eigen::Matrix3d rz =
        Eigen::AngleAxisd(c8.angle_rad(g), Eigen::Vector3d::UnitZ()).toRotationMatrix();
    const std::vector<double> expected = action_of(rz * p, rz * r);
    const std::vector<double> got =
        layout
            .transform_actions(
                Tensor::from_vector({1, 10}, std::span<const double>(action_of(p, r))), g)
            .to_vector();
    for (int i = 0; i < 10; ++i) EXPECT_NEAR(got[i], expected[i], 1e-12) << "g " << g << " i " << i;
  }
  EXPECT_THROW(ActionFieldLayout(layout.type, {0, 0, 1, 2, 3, 4, 5, 6, 7, 8}), UserError);
  // C1 and C2 still type the action.
  EXPECT_EQ(ActionFieldLayout::robot_pose_action(CyclicGroup(1)).type.size(), 10);
  EXPECT_EQ(ActionFieldLayout::robot_pose_action(CyclicGroup(2)).type.size(), 10);
}

EquiConditionalUnet1DOptions small_options(int n) {
  EquiConditionalUnet1DOptions o;
  o.group_order = n;
  o.action_embed_fields = 8;
  o.cond_fields = 6;
  o.diffusion_step_embed_dim = 16;
  o.down_dims = {16, 32};
  o.kernel_size = 5;
  o.n_groups = 8;
  return o;
}

TEST(EquiConditionalUnet1D, EquivariantForC4AndC8) {
  for (int n : {4, 8}) {
    CyclicGroup group(n);
    Rng rng(100 + n);
    EquiConditionalUnet1D net(small_options(n), ActionFieldLayout::robot_pose_action(group), rng);
    const int64_t batch = 3, horizon = 8;
    GeometricTensor sample(Tensor::randn({batch, horizon, 10}, rng), net.layout().type);
    GeometricTensor cond(Tensor::randn({batch, 6 * n}, rng), net.condition_type());
    const Tensor t = Tensor::from_vector({batch}, {3.0, 50.0, 97.0});
    const EquivarianceResult r = check_equivariance(
        [&](const std::vector<GeometricTensor>& x) { return net.forward(x[0], t, &x[1]); },
        {sample, cond});
    std::printf(
        "%s EquiConditionalUnet1D [16, 32]: max relative error %.3g (element %d), %ld "
        "parameters\n",
        group.name().c_str(), r.max_relative_error, r.worst_element,
        static_cast<long>(net.parameter_count()));
    EXPECT_LE(r.max_relative_error, 1e-5);
    // The output depends on the input (the check is not comparing zeros).
    const Tensor y = net.forward(net.layout().to_actions(sample.tensor()), t, cond.tensor());
    EXPECT_EQ(y.shape(), (Shape{batch, horizon, 10}));
    double norm = 0;
    for (double v : y.to_vector()) norm += v * v;
    EXPECT_GT(norm, 1e-3);
  }
}

TEST(EquiConditionalUnet1D, ExtraTimeEmbeddingKeepsEquivariance) {
  // MeanFlow's second time input: an invariant per-sample embedding added to the time embedding.
  CyclicGroup group(8);
  Rng rng(300);
  EquiConditionalUnet1D net(small_options(8), ActionFieldLayout::robot_pose_action(group), rng);
  GeometricTensor sample(Tensor::randn({2, 8, 10}, rng), net.layout().type);
  GeometricTensor cond(Tensor::randn({2, 48}, rng), net.condition_type());
  const Tensor t = Tensor::from_vector({2}, {3.0, 50.0});
  const Tensor extra = Tensor::randn({2, 16}, rng);
  const EquivarianceResult r = check_equivariance(
      [&](const std::vector<GeometricTensor>& x) { return net.forward(x[0], t, &x[1], extra); },
      {sample, cond});
  EXPECT_LE(r.max_relative_error, 1e-5);
  // The extra input changes the output.
  const auto with = net.forward(sample, t, &cond, extra).tensor().to_vector();
  const auto without = net.forward(sample, t, &cond).tensor().to_vector();
  double diff = 0;
  for (size_t i = 0; i < with.size(); ++i) diff += std::abs(with[i] - without[i]);
  EXPECT_GT(diff, 1e-4);
}

TEST(EquiConditionalUnet1D, C1AndC2) {
  // C1 is the plain UNet with linear lifting (no symmetry); C2 types (x, y) as two sign fields.
  for (int n : {1, 2}) {
    CyclicGroup group(n);
    Rng rng(200 + n);
    EquiConditionalUnet1D net(small_options(n), ActionFieldLayout::robot_pose_action(group), rng);
    GeometricTensor sample(Tensor::randn({2, 8, 10}, rng), net.layout().type);
    GeometricTensor cond(Tensor::randn({2, 6 * n}, rng), net.condition_type());
    const Tensor t = Tensor::from_vector({2}, {3.0, 50.0});
    const EquivarianceResult r = check_equivariance(
        [&](const std::vector<GeometricTensor>& x) { return net.forward(x[0], t, &x[1]); },
        {sample, cond});
    EXPECT_LE(r.max_relative_error, 1e-5) << group.name();
    EXPECT_EQ(r.relative_errors.size(), static_cast<size_t>(n));
  }
}

TEST(EquiConditionalUnet1D, ActionOrderFormAgreesWithTypedForm) {
  CyclicGroup group(8);
  Rng rng(7);
  EquiConditionalUnet1D net(small_options(8), ActionFieldLayout::robot_pose_action(group), rng);
  const Tensor actions = Tensor::randn({2, 8, 10}, rng);
  const Tensor cond = Tensor::randn({2, 48}, rng);
  const Tensor t = Tensor::from_vector({2}, {1.0, 2.0});
  const Tensor y = net.forward(actions, t, cond);
  // Rotating actions and condition rotates the prediction, in action order too.
  const Tensor y_rot =
      net.forward(net.layout().transform_actions(actions, 3), t,
                  GeometricTensor(cond, net.condition_type()).transform_channels(3).tensor());
  const auto a = y_rot.to_vector();
  const auto b = net.layout().transform_actions(y, 3).to_vector();
  double err = 0, norm = 0;
  for (size_t i = 0; i < a.size(); ++i) {
    err += (a[i] - b[i]) * (a[i] - b[i]);
    norm += b[i] * b[i];
  }
  EXPECT_LE(std::sqrt(err / norm), 1e-5);
  EXPECT_THROW(net.forward(actions, t, Tensor::randn({2, 47}, rng)), UserError);
  // A backward pass reaches the lifting layer.
  Tensor loss = sum(square(net.forward(actions, t, cond)));
  loss.backward();
  EXPECT_TRUE(net.find_tensor("enc_a.weight_regular_from_irrep1").grad().defined());
}

}  // namespace
}  // namespace efflow::equi
