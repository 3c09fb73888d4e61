// Intertwiner bases: dimensions, orthonormality and the equivariance constraint itself.
#include "efflow/equi/intertwiner.h"

#include <gtest/gtest.h>

namespace efflow::equi {
namespace {

int64_t hom_dim(const Representation& in, const Representation& out) {
  return intertwiner_basis(in, out).rows();
}

TEST(Intertwiner, ExpectedDimensions) {
  CyclicGroup c8(8), c4(4), c1(1);
  const Representation reg8 = Representation::regular(c8);
  const Representation t8 = Representation::trivial(c8);
  const Representation r1 = Representation::irrep(c8, 1);
  EXPECT_EQ(hom_dim(r1, r1), 2);      // rotations and scalings commute with rho_1
  EXPECT_EQ(hom_dim(reg8, reg8), 8);  // circulant matrices
  EXPECT_EQ(hom_dim(t8, reg8), 1);    // the constant vector
  EXPECT_EQ(hom_dim(reg8, t8), 1);
  EXPECT_EQ(hom_dim(r1, reg8), 2);  // rho_1 occurs once in the regular rep, End(rho_1) is 2-D
  EXPECT_EQ(hom_dim(r1, Representation::irrep(c8, 2)), 0);
  EXPECT_EQ(hom_dim(r1, t8), 0);
  EXPECT_EQ(hom_dim(Representation::irrep(c8, 4), reg8), 1);
  EXPECT_EQ(hom_dim(Representation::irrep(c4, 1), Representation::irrep(c4, 1)), 2);
  EXPECT_EQ(hom_dim(Representation::regular(c4), Representation::regular(c4)), 4);
  EXPECT_EQ(hom_dim(Representation::regular(c1), Representation::regular(c1)), 1);
  // Field types: sum over field pairs.
  FieldType action = FieldType::repeated(r1, 4) + FieldType::trivial(c8, 2);
  FieldType hidden = FieldType::regular(c8, 3);
  EXPECT_EQ(intertwiner_basis(action, hidden).size(), 3u * (4 * 2 + 2 * 1));
}

TEST(Intertwiner, BasisIsOrthonormalAndEquivariant) {
  CyclicGroup c8(8);
  FieldType in = FieldType::repeated(Representation::irrep(c8, 1), 2) + FieldType::trivial(c8, 1);
  FieldType out = FieldType::regular(c8, 1) + FieldType::repeated(Representation::irrep(c8, 1), 1);
  const std::vector<Eigen::MatrixXd> basis = intertwiner_basis(in, out);
  ASSERT_FALSE(basis.empty());
  for (size_t i = 0; i < basis.size(); ++i) {
    for (int g = 0; g < 8; ++g) {
      EXPECT_LT((basis[i] * in.matrix(g) - out.matrix(g) * basis[i]).norm(), 1e-12);
    }
    for (size_t j = 0; j < basis.size(); ++j) {
      EXPECT_NEAR((basis[i].array() * basis[j].array()).sum(), i == j ? 1.0 : 0.0, 1e-12);
    }
  }
}

TEST(Intertwiner, GeneralSolverFindsCommutant) {
  // W A = B W for A = B = diag(1, -1): diagonal matrices, 2-D.
  Eigen::MatrixXd a(2, 2);
  a << 1, 0, 0, -1;
  EXPECT_EQ(solve_intertwiner_space(a, a).rows(), 2);
}

}  // namespace
}  // namespace efflow::equi
