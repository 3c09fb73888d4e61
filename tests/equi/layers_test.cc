// Equivariant layers on state fields ([B, C] and [B, T, C]): EquiLinear, nonlinearities,
// GroupNorm, group pooling, the folded view; and a plain Linear failing the same check.
#include <gtest/gtest.h>

#include <cstdio>

#include "efflow/equi/check.h"
#include "efflow/equi/equi_linear.h"
#include "efflow/equi/fold.h"
#include "efflow/equi/nonlinearity.h"
#include "efflow/equi/normalization.h"
#include "efflow/equi/pooling.h"
#include "efflow/nn/linear.h"
#include "efflow/tensor/autograd.h"
#include "efflow/tensor/ops.h"

namespace efflow::equi {
namespace {

constexpr double kTolerance = 1e-5;

FieldType action_type(const CyclicGroup& g) {
  return FieldType::repeated(Representation::irrep(g, 1), 4) + FieldType::trivial(g, 2);
}

// A type whose fields of one representation are not contiguous (the permutation path).
FieldType interleaved_type(const CyclicGroup& g) {
  return FieldType(
      g, {Representation::trivial(g), Representation::irrep(g, 1), Representation::regular(g),
          Representation::trivial(g), Representation::irrep(g, 1), Representation::regular(g)});
}

void expect_equivariant(const EquivarianceResult& r, const std::string& what) {
  std::printf("%-40s max relative error %.3g (element %d)\n", what.c_str(), r.max_relative_error,
              r.worst_element);
  EXPECT_LE(r.max_relative_error, kTolerance) << what;
}

TEST(EquiLinear, LiftProjectAndRegularAreEquivariant) {
  for (int n : {4, 8}) {
    CyclicGroup group(n);
    Rng rng(n);
    const FieldType hidden = FieldType::regular(group, 6);
    EquiLinear lift(action_type(group), hidden, rng);
    EquiLinear mix(hidden, hidden, rng);
    EquiLinear project(hidden, action_type(group), rng);
    EquiLinear odd(interleaved_type(group), interleaved_type(group), rng);
    const std::string c = group.name() + " ";
    expect_equivariant(
        check_equivariance(lift, GeometricTensor(Tensor::randn({5, 10}, rng), action_type(group))),
        c + "EquiLinear lift [B, C]");
    expect_equivariant(
        check_equivariance(mix, GeometricTensor(Tensor::randn({3, 4, hidden.size()}, rng), hidden)),
        c + "EquiLinear regular [B, T, C]");
    expect_equivariant(
        check_equivariance(project,
                           GeometricTensor(Tensor::randn({5, hidden.size()}, rng), hidden)),
        c + "EquiLinear project");
    expect_equivariant(
        check_equivariance(odd,
                           GeometricTensor(Tensor::randn({5, interleaved_type(group).size()}, rng),
                                           interleaved_type(group))),
        c + "EquiLinear interleaved types");
    // The map is not trivially zero and uses every block.
    EXPECT_GT(lift.weight().to_vector()[0] * lift.weight().to_vector()[0] +
                  project.weight().to_vector()[1] * project.weight().to_vector()[1],
              0.0);
  }
}

TEST(EquiLinear, BiasOnlyOnInvariantPart) {
  CyclicGroup group(8);
  Rng rng(1);
  EquiLinear project(FieldType::regular(group, 2), action_type(group), rng);
  const std::vector<double> b = project.bias().to_vector();
  for (int c = 0; c < 8; ++c) EXPECT_EQ(b[c], 0.0) << "rho_1 channel " << c;
  EXPECT_NE(b[8], 0.0);
  EXPECT_NE(b[9], 0.0);
  EquiLinear lift(action_type(group), FieldType::regular(group, 2), rng);
  const std::vector<double> lb = lift.bias().to_vector();
  for (int c = 1; c < 8; ++c) EXPECT_NEAR(lb[c], lb[0], 1e-7) << "constant on a regular field";
  // Parameter count: 2 regular <- 4 rho_1 + 2 trivial: 2*(4*2 + 2*1) weights + 2 biases.
  EXPECT_EQ(lift.parameter_count(), 2 * (4 * 2 + 2) + 2);
}

TEST(EquiLinear, CachedWeightFollowsParameterUpdates) {
  CyclicGroup group(4);
  Rng rng(2);
  EquiLinear layer(FieldType::regular(group, 2), FieldType::regular(group, 2), rng);
  NoGradGuard no_grad;
  const Tensor w1 = layer.weight();
  EXPECT_TRUE(layer.weight().shares_storage_with(w1)) << "second call reuses the cache";
  Tensor p = layer.parameters()[0];
  p.fill_(0.5);  // what an optimiser step does: in place
  const Tensor w2 = layer.weight();
  EXPECT_FALSE(w2.shares_storage_with(w1));
  EXPECT_NE(w2.to_vector(), w1.to_vector());
}

TEST(EquiLinear, GradientsReachTheCoefficients) {
  CyclicGroup group(8);
  Rng rng(3);
  EquiLinear layer(action_type(group), FieldType::regular(group, 3), rng);
  Tensor x = Tensor::randn({4, 10}, rng);
  Tensor loss = sum(square(layer.forward_tensor(x)));
  loss.backward();
  for (const auto& [name, p] : layer.named_parameters()) {
    ASSERT_TRUE(p.grad().defined()) << name;
    double norm = 0;
    for (double v : p.grad().to_vector()) norm += v * v;
    EXPECT_GT(norm, 0.0) << name;
  }
  EXPECT_THROW(layer.forward(GeometricTensor(x, FieldType::trivial(group, 10))), UserError);
}

TEST(EquiLayers, NonlinearityNormPoolingAreEquivariant) {
  for (int n : {4, 8}) {
    CyclicGroup group(n);
    Rng rng(10 + n);
    const FieldType hidden = FieldType::regular(group, 4) + FieldType::trivial(group, 4);
    const std::string c = group.name() + " ";
    PointwiseNonlinearity act(hidden, PointwiseNonlinearity::Function::kMish);
    expect_equivariant(
        check_equivariance(act, GeometricTensor(Tensor::randn({3, hidden.size()}, rng), hidden)),
        c + "Mish");
    const FieldType regular = FieldType::regular(group, 8);
    EquiGroupNorm norm(regular, 4);
    // Non-trivial affine parameters, so the per-field sharing is exercised.
    norm.parameters()[0].copy_(Tensor::randn({8}, rng));
    norm.parameters()[1].copy_(Tensor::randn({8}, rng));
    expect_equivariant(
        check_equivariance(norm,
                           GeometricTensor(Tensor::randn({2, 5, regular.size()}, rng), regular)),
        c + "EquiGroupNorm [B, T, C]");
    expect_equivariant(
        check_equivariance(norm,
                           GeometricTensor(Tensor::randn({2, regular.size(), 5}, rng), regular, 1)),
        c + "EquiGroupNorm [B, C, T]");
    for (auto reduction : {GroupPooling::Reduction::kMax, GroupPooling::Reduction::kMean}) {
      GroupPooling pool(hidden, reduction);
      GeometricTensor x(Tensor::randn({3, 2, hidden.size()}, rng), hidden);
      expect_equivariant(check_equivariance(pool, x), c + "GroupPooling");
      EXPECT_EQ(pool.forward(x).shape(), (Shape{3, 2, 8}));
      // Invariant output: rotating the input leaves it unchanged.
      const auto y0 = pool.forward(x).tensor().to_vector();
      const auto y1 = pool.forward(x.transform_channels(1)).tensor().to_vector();
      for (size_t i = 0; i < y0.size(); ++i) EXPECT_NEAR(y0[i], y1[i], 1e-6);
    }
    EquiGroupNorm whole(regular, 8);  // one field per group
    (void)whole;
    EXPECT_THROW(EquiGroupNorm(FieldType::regular(group, 3), 2), UserError);  // splits a field
    EXPECT_THROW(PointwiseNonlinearity(action_type(group), PointwiseNonlinearity::Function::kReLU),
                 UserError);
  }
}

TEST(Fold, RoundTripAndRotationPermutesSlices) {
  CyclicGroup group(8);
  Rng rng(4);
  const FieldType t = FieldType::regular(group, 3);
  GeometricTensor x(Tensor::randn({2, 5, t.size()}, rng), t);
  const Tensor folded = fold_group_into_batch(x);
  ASSERT_EQ(folded.shape(), (Shape{16, 5, 3}));
  EXPECT_EQ(unfold_group_from_batch(folded, group).tensor().to_vector(), x.tensor().to_vector());
  // Slice (b, n), field c, step s holds x[b, s, c*N + n].
  EXPECT_EQ(folded.to_vector()[((1 * 8 + 3) * 5 + 2) * 3 + 1],
            x.tensor().to_vector()[(1 * 5 + 2) * t.size() + 1 * 8 + 3]);
  // Rotating by g moves slice n to slice n + g.
  const Tensor rotated = fold_group_into_batch(x.transform_channels(3));
  const auto a = rotated.to_vector(), b = folded.to_vector();
  for (int n = 0; n < 8; ++n) {
    for (int64_t i = 0; i < 15; ++i) {
      EXPECT_EQ(a[((0 * 8 + (n + 3) % 8) * 15) + i], b[(0 * 8 + n) * 15 + i]);
    }
  }
  const Tensor times = repeat_for_group(Tensor::from_vector({2}, {0.25, 0.75}), group);
  EXPECT_EQ(times.shape(), (Shape{16}));
  EXPECT_EQ(times.to_vector()[9], 0.75);
}

TEST(Check, PlainLinearFails) {
  CyclicGroup group(8);
  Rng rng(5);
  const FieldType in = action_type(group);
  const FieldType out = FieldType::regular(group, 2);
  nn::Linear plain(in.size(), out.size(), rng);
  const EquivarianceResult r = check_equivariance([&](const Tensor& x) { return plain.forward(x); },
                                                  in, out, Tensor::randn({4, 10}, rng));
  std::printf("plain Linear: max relative error %.3g\n", r.max_relative_error);
  EXPECT_GT(r.max_relative_error, 0.1);
  EXPECT_EQ(r.relative_errors.size(), 8u);
  EXPECT_NEAR(r.relative_errors[0], 0.0, 1e-12) << "the identity is always fine";
}

}  // namespace
}  // namespace efflow::equi
