// Gradients through the basis expansion (EquiLinear, EquiConv2d, EquiGroupNorm) in float64,
// against central differences; the numeric side also exercises the weight cache, which must
// notice every in-place perturbation of the coefficients.
#include "efflow/tensor/gradcheck.h"

#include <gtest/gtest.h>

#include "efflow/equi/conv2d.h"
#include "efflow/equi/equi_linear.h"
#include "efflow/equi/normalization.h"

namespace efflow::equi {
namespace {

std::vector<Tensor> with_input(const nn::Module& m, const Tensor& x) {
  std::vector<Tensor> inputs = m.parameters();
  inputs.push_back(x);
  return inputs;
}

TEST(EquiGradcheck, EquiLinear) {
  CyclicGroup group(4);
  Rng rng(1);
  const FieldType in(group, {Representation::irrep(group, 1), Representation::trivial(group),
                             Representation::regular(group)});
  const FieldType out(group, {Representation::regular(group), Representation::irrep(group, 1),
                              Representation::trivial(group)});
  EquiLinear layer(in, out, rng);
  layer.to(DType::kFloat64);
  Tensor x = Tensor::randn({3, in.size()}, rng, DType::kFloat64).set_requires_grad();
  const GradCheckResult r =
      gradcheck([&](const std::vector<Tensor>& v) { return layer.forward_tensor(v.back()); },
                with_input(layer, x));
  EXPECT_TRUE(r.ok) << r.log;
  EXPECT_GT(r.checked, 0);
}

TEST(EquiGradcheck, EquiConv2dAndGroupNorm) {
  CyclicGroup group(4);
  Rng rng(2);
  const FieldType in = FieldType::trivial(group, 1) + FieldType::regular(group, 1);
  const FieldType out = FieldType::regular(group, 2);
  EquiConv2d conv(in, out, EquiConv2dOptions{.kernel_size = 3}, rng);
  conv.to(DType::kFloat64);
  EquiGroupNorm norm(out, 2);
  norm.to(DType::kFloat64);
  Tensor x = Tensor::randn({1, in.size(), 5, 5}, rng, DType::kFloat64).set_requires_grad();
  std::vector<Tensor> inputs = conv.parameters();
  for (const Tensor& p : norm.parameters()) inputs.push_back(p);
  inputs.push_back(x);
  const GradCheckResult r = gradcheck(
      [&](const std::vector<Tensor>& v) {
        return norm.forward(conv.forward(GeometricTensor(v.back(), in, 1))).tensor();
      },
      inputs);
  EXPECT_TRUE(r.ok) << r.log;
}

}  // namespace
}  // namespace efflow::equi
