// EquiConv2d and image rotation: exact for quarter turns, measured for 45 degrees (C8).
#include "efflow/equi/conv2d.h"

#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>

#include "efflow/equi/check.h"
#include "efflow/equi/image_rotation.h"
#include "efflow/equi/nonlinearity.h"
#include "efflow/equi/pooling.h"
#include "efflow/tensor/autograd.h"
#include "efflow/tensor/ops.h"

namespace efflow::equi {
namespace {

// The bound asserted for one C8 layer pair under 45-degree rotations of smooth, centre-masked
// inputs (bilinear image rotation + sampled filters); the measured value is printed.
constexpr double k45DegreeBound = 0.02;

TEST(ImageRotation, QuarterTurnsArePermutations) {
  CyclicGroup c4(4);
  Tensor img = Tensor::from_vector({1, 1, 2, 2}, {1, 2, 3, 4});  // rows (1 2), (3 4)
  // Counter-clockwise quarter turn: the top-right pixel goes to the top left.
  EXPECT_EQ(rotate_image_plane(img, c4, 1).to_vector(), (std::vector<double>{2, 4, 1, 3}));
  Rng rng(1);
  Tensor x = Tensor::randn({2, 3, 7, 7}, rng);
  Tensor y = x;
  for (int i = 0; i < 4; ++i) y = rotate_image_plane(y, c4, 1);
  EXPECT_EQ(y.to_vector(), x.to_vector());
  // C8's element 2 is the same quarter turn.
  EXPECT_EQ(rotate_image_plane(x, CyclicGroup(8), 2).to_vector(),
            rotate_image_plane(x, c4, 1).to_vector());
}

TEST(ImageRotation, FortyFiveDegreesTwiceIsCloseToAQuarterTurn) {
  CyclicGroup c8(8);
  Rng rng(2);
  Tensor x = smooth_test_images(1, 1, 33, 14, rng);
  Tensor twice = rotate_image_plane(rotate_image_plane(x, c8, 1), c8, 1);
  Tensor once = rotate_image_plane(x, c8, 2);
  double err = 0, norm = 0;
  const auto a = twice.to_vector(), b = once.to_vector();
  for (size_t i = 0; i < a.size(); ++i) {
    err += (a[i] - b[i]) * (a[i] - b[i]);
    norm += b[i] * b[i];
  }
  EXPECT_LT(std::sqrt(err / norm), 0.05);  // measured 0.031: bilinear blurs twice
}

TEST(SteerableBasis, FiltersSatisfyTheConstraintForQuarterTurns) {
  CyclicGroup c8(8);
  const Representation reg = Representation::regular(c8);
  const Representation r1 = Representation::irrep(c8, 1);
  const Representation t = Representation::trivial(c8);
  for (auto [in, out] : {std::pair{t, reg}, std::pair{reg, reg}, std::pair{r1, reg},
                         std::pair{reg, t}, std::pair{r1, r1}}) {
    const Eigen::MatrixXd& basis = steerable_filter_basis(in, out, 5, 0.6);
    ASSERT_GT(basis.rows(), 0) << in.name() << " -> " << out.name();
    const int da = in.size(), db = out.size();
    // W(R_g p) = rho_out(g) W(p) rho_in(g)^T at every grid point, for the quarter turn g = 2.
    const Eigen::MatrixXd a = in.matrix(2), b = out.matrix(2);
    for (int64_t k = 0; k < basis.rows(); ++k) {
      double worst = 0;
      for (int u = 0; u < 5; ++u) {
        for (int v = 0; v < 5; ++v) {
          // p = (x, y) = (v - 2, 2 - u); R p = (-y, x) -> (u', v') = (2 - x, 2 - y).
          const int x = v - 2, y = 2 - u;
          const int u2 = 2 - x, v2 = 2 + (-y);
          Eigen::MatrixXd w(db, da), w_rot(db, da);
          for (int o = 0; o < db; ++o) {
            for (int c = 0; c < da; ++c) {
              w(o, c) = basis(k, (o * da + c) * 25 + u * 5 + v);
              w_rot(o, c) = basis(k, (o * da + c) * 25 + u2 * 5 + v2);
            }
          }
          worst = std::max(worst, (w_rot - b * w * a.transpose()).norm());
        }
      }
      EXPECT_LT(worst, 1e-10) << in.name() << " -> " << out.name() << " basis " << k;
    }
  }
  // Invariant (trivial -> trivial) C8 filters are isotropic: one per ring.
  EXPECT_EQ(steerable_filter_basis(t, t, 5, 0.6).rows(), 3);
}

struct ConvNet {
  ConvNet(const CyclicGroup& group, Rng& rng)
      : in(FieldType::trivial(group, 2)),
        hidden(FieldType::regular(group, 3)),
        lift(in, hidden, EquiConv2dOptions{.kernel_size = 5}, rng),
        act(hidden, PointwiseNonlinearity::Function::kReLU),
        conv(hidden, hidden, EquiConv2dOptions{.kernel_size = 3}, rng) {}
  GeometricTensor operator()(const GeometricTensor& x) const {
    return conv.forward(act.forward(lift.forward(x)));
  }
  FieldType in, hidden;
  EquiConv2d lift;
  PointwiseNonlinearity act;
  EquiConv2d conv;
};

TEST(EquiConv2d, ExactForQuarterTurns) {
  for (int n : {4, 8}) {
    CyclicGroup group(n);
    Rng rng(n);
    ConvNet net(group, rng);
    GeometricTensor x(Tensor::randn({2, 2, 11, 11}, rng), net.in, 1);
    EquivarianceCheckOptions quarter;
    for (int g = 0; g < n; ++g) {
      if (group.is_quarter_turn(g)) quarter.elements.push_back(g);
    }
    const EquivarianceResult r = check_equivariance(
        [&](const std::vector<GeometricTensor>& v) { return net(v[0]); }, {x}, quarter);
    std::printf("%s EquiConv2d (lift 5x5 + ReLU + 3x3), quarter turns: %.3g\n",
                group.name().c_str(), r.max_relative_error);
    EXPECT_LE(r.max_relative_error, 1e-5);
    // The irrep path: a vector field in, regular out.
    FieldType vec = FieldType::repeated(Representation::irrep(group, 1), 1);
    EquiConv2d from_vectors(vec, FieldType::regular(group, 2), EquiConv2dOptions{.kernel_size = 3},
                            rng);
    EXPECT_LE(check_equivariance(from_vectors,
                                 GeometricTensor(Tensor::randn({1, 2, 9, 9}, rng), vec, 1), quarter)
                  .max_relative_error,
              1e-5);
  }
}

TEST(EquiConv2d, FortyFiveDegreesOnSmoothMaskedInputs) {
  CyclicGroup group(8);
  Rng rng(8);
  ConvNet net(group, rng);
  const int64_t size = 41;
  GeometricTensor x(smooth_test_images(2, 2, size, 16, rng), net.in, 1);
  EquivarianceCheckOptions odd;
  odd.elements = {1, 3, 5, 7};
  odd.mask_radius = 13;  // away from the taper and the zero padding
  const EquivarianceResult r = check_equivariance(
      [&](const std::vector<GeometricTensor>& v) { return net(v[0]); }, {x}, odd);
  std::printf(
      "C8 EquiConv2d, 45-degree rotations on smooth masked %ldx%ld inputs: %.3g "
      "(bound %.3g)\n",
      static_cast<long>(size), static_cast<long>(size), r.max_relative_error, k45DegreeBound);
  EXPECT_LE(r.max_relative_error, k45DegreeBound);
  // The rotated input is not just the same input: the check compares different images.
  EXPECT_GT(r.max_relative_error, 0.0);
  // And invariant features after group pooling stay close too.
  GroupPooling pool(net.hidden, GroupPooling::Reduction::kMax);
  const EquivarianceResult pooled = check_equivariance(
      [&](const std::vector<GeometricTensor>& v) { return pool.forward(net(v[0])); }, {x}, odd);
  EXPECT_LE(pooled.max_relative_error, k45DegreeBound);
}

TEST(EquiConv2d, CachesFilterAndRejectsWrongInput) {
  CyclicGroup group(4);
  Rng rng(3);
  EquiConv2d conv(FieldType::regular(group, 1), FieldType::regular(group, 2), EquiConv2dOptions{},
                  rng);
  EXPECT_EQ(conv.weight().shape(), (Shape{8, 4, 3, 3}));
  {
    NoGradGuard no_grad;
    EXPECT_TRUE(conv.weight().shares_storage_with(conv.weight()));
  }
  EXPECT_THROW(
      conv.forward(GeometricTensor(Tensor::ones({1, 4, 5, 5}), FieldType::trivial(group, 4), 1)),
      UserError);
  EXPECT_THROW(EquiConv2d(FieldType::regular(group, 1), FieldType::regular(group, 1),
                          EquiConv2dOptions{.kernel_size = 4}, rng),
               UserError);
}

}  // namespace
}  // namespace efflow::equi
