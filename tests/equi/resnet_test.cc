// EquiResNet, the rotating camera's encoder: exact for quarter turns on even and odd image
// sizes (every stride and the head respect the grid), measured for 45 degrees (C8), a
// gradient reaches every parameter, and options that do not fit are refused.
#include "efflow/equi/resnet.h"

#include <gtest/gtest.h>

#include <cstdio>

#include "efflow/equi/check.h"
#include "efflow/tensor/autograd.h"
#include "efflow/tensor/ops.h"

namespace efflow::equi {
namespace {

EquiResNetOptions small_options() {
  EquiResNetOptions o;
  o.stage_fields = {2, 4};
  o.blocks_per_stage = 1;
  o.out_fields = 3;
  o.fields_per_group = 2;
  return o;
}

EquivarianceCheckOptions quarter_turns(const CyclicGroup& group) {
  EquivarianceCheckOptions o;
  for (int g = 0; g < group.order(); ++g) {
    if (group.is_quarter_turn(g)) o.elements.push_back(g);
  }
  return o;
}

// 36: 36 -> 18 -> 9 (head 9x9); 37: 37 -> 19 -> 10 -> 5 (an even grid is halved once more);
// 16: 16 -> 8 -> 4 -> 2 -> 1 (twice more); 76 with four stages, the image encoder's:
// 76 -> 38 -> 19 -> 10 -> 5.
TEST(EquiResNet, ExactForQuarterTurnsOnEvenAndOddImages) {
  for (int n : {4, 8}) {
    for (int64_t size : {16, 36, 37, 76}) {
      const CyclicGroup group(n);
      Rng rng(static_cast<uint64_t>(n * 100 + size));
      EquiResNetOptions options = small_options();
      if (size == 76) options.stage_fields = {2, 2, 4, 4};
      const EquiResNet net(group, size, options, rng);
      const GeometricTensor x(Tensor::randn({2, 3, size, size}, rng), net.in_type(), 1);
      NoGradGuard no_grad;
      EXPECT_EQ(net.forward(x).shape(), (Shape{2, 3 * n}));
      const EquivarianceResult r = check_equivariance(net, x, quarter_turns(group));
      std::printf("%s EquiResNet on %ldx%ld, quarter turns: %.3g\n", group.name().c_str(),
                  static_cast<long>(size), static_cast<long>(size), r.max_relative_error);
      EXPECT_LE(r.max_relative_error, 1e-5) << n << " " << size;
    }
  }
}

TEST(EquiResNet, FortyFiveDegreesOnSmoothMaskedImages) {
  const CyclicGroup group(8);
  Rng rng(45);
  const EquiResNet net(group, 41, small_options(), rng);
  const GeometricTensor x(smooth_test_images(2, 3, 41, 16, rng), net.in_type(), 1);
  EquivarianceCheckOptions odd;
  odd.elements = {1, 3, 5, 7};
  const EquivarianceResult r = check_equivariance(net, x, odd);
  std::printf("C8 EquiResNet, 45-degree rotations of smooth masked 41x41 images: %.3g\n",
              r.max_relative_error);
  EXPECT_GT(r.max_relative_error, 0.0);
  EXPECT_LE(r.max_relative_error, 0.5);
}

TEST(EquiResNet, GradientsReachEveryParameter) {
  const CyclicGroup group(4);
  Rng rng(2);
  const EquiResNet net(group, 20, small_options(), rng);
  const GeometricTensor x(Tensor::randn({2, 3, 20, 20}, rng), net.in_type(), 1);
  sum(net.forward(x).tensor() * Tensor::randn({2, 12}, rng)).backward();
  for (const auto& [name, p] : net.named_parameters()) {
    ASSERT_TRUE(p.grad().defined()) << name;
    double norm = 0;
    for (double g : p.grad().to_vector()) norm += g * g;
    EXPECT_GT(norm, 0.0) << name;
  }
}

TEST(EquiResNet, OptionsThatDoNotFitAreRefused) {
  const CyclicGroup group(8);
  Rng rng(1);
  EquiResNetOptions even_stem = small_options();
  even_stem.stem_kernel = 4;
  EXPECT_THROW(EquiResNet(group, 36, even_stem, rng), UserError);
  EquiResNetOptions odd_fields = small_options();
  odd_fields.stage_fields = {3, 4};
  EXPECT_THROW(EquiResNet(group, 36, odd_fields, rng), UserError);
  EXPECT_THROW(EquiResNet(group, 3, small_options(), rng), UserError);
}

}  // namespace
}  // namespace efflow::equi
