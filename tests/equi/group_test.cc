// C_N, its representations, field types and the channel action.
#include "efflow/equi/group.h"

#include <gtest/gtest.h>

#include <cmath>

#include "efflow/equi/equi.h"  // the umbrella header compiles on its own
#include "efflow/equi/field_type.h"

namespace efflow::equi {
namespace {

TEST(CyclicGroup, CompositionInverseAngle) {
  CyclicGroup c8(8);
  EXPECT_EQ(c8.compose(5, 6), 3);
  EXPECT_EQ(c8.inverse(3), 5);
  EXPECT_EQ(c8.inverse(0), 0);
  EXPECT_NEAR(c8.angle_rad(2), M_PI / 2, 1e-15);
  EXPECT_TRUE(c8.is_quarter_turn(6));
  EXPECT_FALSE(c8.is_quarter_turn(3));
  EXPECT_EQ(CyclicGroup(1).elements().size(), 1u);
  EXPECT_THROW(CyclicGroup(0), UserError);
}

TEST(Representation, AreHomomorphisms) {
  for (int n : {1, 2, 3, 4, 8}) {
    CyclicGroup group(n);
    std::vector<Representation> reps = {Representation::regular(group)};
    for (int k = 0; 2 * k <= n; ++k) reps.push_back(Representation::irrep(group, k));
    for (const Representation& rep : reps) {
      for (int a = 0; a < n; ++a) {
        // Orthogonal, and rho(a) rho(b) = rho(a b).
        const Eigen::MatrixXd ra = rep.matrix(a);
        EXPECT_LT((ra * ra.transpose() - Eigen::MatrixXd::Identity(rep.size(), rep.size())).norm(),
                  1e-12);
        for (int b = 0; b < n; ++b) {
          EXPECT_LT((ra * rep.matrix(b) - rep.matrix(group.compose(a, b))).norm(), 1e-12)
              << rep.name() << " of " << group.name();
        }
      }
    }
  }
}

TEST(Representation, SizesAndNames) {
  CyclicGroup c8(8);
  EXPECT_EQ(Representation::irrep(c8, 0).size(), 1);
  EXPECT_EQ(Representation::irrep(c8, 3).size(), 2);
  EXPECT_EQ(Representation::irrep(c8, 4).size(), 1);
  EXPECT_EQ(Representation::irrep(c8, 4).name(), "sign");
  EXPECT_EQ(Representation::irrep(c8, 4).matrix(3)(0, 0), -1.0);
  EXPECT_EQ(Representation::regular(c8).size(), 8);
  EXPECT_THROW(Representation::irrep(c8, 5), UserError);
  // Quarter turns are exact: rho_1(90 degrees) = [[0, -1], [1, 0]].
  const Eigen::MatrixXd q = Representation::irrep(c8, 1).matrix(2);
  EXPECT_EQ(q(0, 0), 0.0);
  EXPECT_EQ(q(1, 0), 1.0);
  // The regular representation moves component h to g + h.
  EXPECT_EQ(Representation::regular(c8).matrix(3)(5, 2), 1.0);
}

TEST(FieldType, BlockDiagonalMatrixAndName) {
  CyclicGroup c4(4);
  FieldType t = FieldType::repeated(Representation::irrep(c4, 1), 2) + FieldType::trivial(c4, 1) +
                FieldType::regular(c4, 1);
  EXPECT_EQ(t.size(), 2 * 2 + 1 + 4);
  EXPECT_EQ(t.num_fields(), 4);
  EXPECT_EQ(t.field_offset(3), 5);
  EXPECT_EQ(t.name(), "C4[2 irrep1 + 1 trivial + 1 regular]");
  const Eigen::MatrixXd m = t.matrix(1);
  EXPECT_LT((m.block(2, 2, 2, 2) - Representation::irrep(c4, 1).matrix(1)).norm(), 1e-15);
  EXPECT_EQ(m(4, 4), 1.0);
  EXPECT_EQ(m(0, 4), 0.0);
  EXPECT_FALSE(t.is_permutation_type());
}

TEST(GeometricTensor, ChannelActionRotatesVectors) {
  CyclicGroup c8(8);
  FieldType t = FieldType::repeated(Representation::irrep(c8, 1), 1) + FieldType::trivial(c8, 1);
  GeometricTensor x(Tensor::from_vector({1, 3}, {1.0, 0.0, 5.0}), t);
  const std::vector<double> y = x.transform_channels(1).tensor().to_vector();
  EXPECT_NEAR(y[0], std::sqrt(0.5), 1e-6);
  EXPECT_NEAR(y[1], std::sqrt(0.5), 1e-6);
  EXPECT_NEAR(y[2], 5.0, 1e-6);
  // Channel axis 1 of an image-like tensor.
  GeometricTensor img(Tensor::ones({2, 3, 4, 4}), t, 1);
  EXPECT_EQ(img.transform_channels(2).shape(), (Shape{2, 3, 4, 4}));
  EXPECT_THROW(GeometricTensor(Tensor::ones({2, 4}), t), UserError);
  EXPECT_THROW(x.expect(FieldType::trivial(c8, 3), -1, "test"), UserError);
}

TEST(GeometricTensor, AddAndConcatFields) {
  CyclicGroup c8(8);
  const FieldType reg = FieldType::regular(c8, 1);
  const FieldType vec = FieldType::repeated(Representation::irrep(c8, 1), 1);
  GeometricTensor a(Tensor::ones({2, 8}), reg), b(Tensor::ones({2, 2}), vec);
  EXPECT_EQ(add(a, a).tensor().to_vector()[3], 2.0);
  EXPECT_THROW(add(a, b), UserError);
  const GeometricTensor ab = concat_fields({a, b});
  EXPECT_EQ(ab.type(), reg + vec);
  EXPECT_EQ(ab.shape(), (Shape{2, 10}));
  // The channel action of the sum is the sum of the actions.
  const auto joint = ab.transform_channels(1).tensor().to_vector();
  const auto parts =
      concat_fields({a.transform_channels(1), b.transform_channels(1)}).tensor().to_vector();
  for (size_t i = 0; i < joint.size(); ++i) EXPECT_NEAR(joint[i], parts[i], 1e-7);
}

}  // namespace
}  // namespace efflow::equi
