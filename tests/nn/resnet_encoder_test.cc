#include "efflow/nn/resnet_encoder.h"

#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>

#include "efflow/data/checkpoint_file.h"
#include "efflow/nn/init.h"
#include "efflow/tensor/autograd.h"
#include "efflow/tensor/ops.h"

namespace efflow::nn {
namespace {

TEST(SpatialSoftmax, PeakedMapsGiveTheirPixelCoordinates) {
  Rng rng(1);
  SpatialSoftmax head(2, 2, rng);
  // 1x1 conv set to the identity, so the keypoint maps are the input channels.
  Tensor w = head.find_tensor("nets.weight");
  w.copy_(Tensor::from_vector({2, 2, 1, 1}, {1.0, 0.0, 0.0, 1.0}));
  head.find_tensor("nets.bias").fill_(0.0);
  // Channel 0 peaks at (row 0, col 4) = (x 1, y -1); channel 1 at (row 1, col 0) = (x -1, y 0).
  std::vector<double> x(2 * 3 * 5, 0.0);
  x[0 * 15 + 0 * 5 + 4] = 60.0;
  x[1 * 15 + 1 * 5 + 0] = 60.0;
  Tensor out = head.forward(Tensor::from_vector({1, 2, 3, 5}, x).to(DType::kFloat32));
  ASSERT_EQ(out.shape(), (Shape{1, 4}));
  std::vector<double> v = out.to_vector();
  EXPECT_NEAR(v[0], 1.0, 1e-6);
  EXPECT_NEAR(v[1], -1.0, 1e-6);
  EXPECT_NEAR(v[2], -1.0, 1e-6);
  EXPECT_NEAR(v[3], 0.0, 1e-6);
}

// Weights from the formula of tests/golden/make_nn_fixtures.py (formula_weights), keyed by the
// PyTorch parameter index stored in the fixture.
void set_formula_weights(const Archive& golden, Module& module) {
  const auto names = golden.names_in("param_index");
  ASSERT_EQ(names.size(), module.named_parameters().size());
  for (const std::string& name : names) {
    Tensor p = module.find_tensor(name);  // throws if the names differ
    const double k = golden.get("param_index/" + name).item();
    std::vector<double> v(static_cast<size_t>(p.numel()));
    double base = 0, amp = 0.1;
    if (p.dim() >= 2) {
      amp = std::sqrt(3.0 / static_cast<double>(fan_in(p.shape())));
    } else if (("." + name).find(".bn") != std::string::npos ||
               name.find("downsample.1") != std::string::npos) {
      base = name.ends_with("weight") ? 1.0 : 0.0;
    }
    for (size_t i = 0; i < v.size(); ++i)
      v[i] = static_cast<float>(base + amp * std::sin(0.7 * static_cast<double>(i) + k));
    p.copy_(Tensor::from_vector(p.shape(), std::span<const double>(v)).to(p.dtype()));
  }
}

// Relative to the tensor's scale, with a floor for gradients that are zero in exact arithmetic
// (the keypoint conv's bias: a softmax ignores a per-map shift), where both sides are round-off.
double rel_error(const Tensor& actual, const Tensor& expected, double floor = 1e-30) {
  EXPECT_EQ(actual.shape(), expected.shape());
  std::vector<double> a = actual.to_vector(), e = expected.to_vector();
  double err = 0, scale = 0;
  for (size_t i = 0; i < a.size() && i < e.size(); ++i) {
    err = std::max(err, std::abs(a[i] - e[i]));
    scale = std::max(scale, std::abs(e[i]));
  }
  return err / std::max(scale, floor);
}

// Against PyTorch (torchvision's BasicBlock with GroupNorm, robomimic's SpatialSoftmax), in
// float64: output, input gradient, every parameter gradient's sum and sum of squares, and the
// full gradients of the small parameters. Measured float64 agreement: ~1e-11 (output) and
// ~6e-10 (worst gradient), looser than the UNet's 1e-14; the tolerances leave 10x margin.
TEST(ResNet18Encoder, MatchesPyTorchInFloat64) {
  Archive golden =
      load_archive(std::string(EFFLOW_TEST_DATA_DIR) + "/golden/nn/resnet18_encoder.h5");
  Rng rng(2);
  ResNet18Encoder encoder(ResNet18EncoderOptions{}, rng);
  // torchvision's resnet18 without fc: 11,176,512 (GroupNorm has BatchNorm's parameter count);
  // plus the 1x1 keypoint conv (512*32 + 32) and the Linear (64*64 + 64).
  EXPECT_EQ(encoder.parameter_count(), 11176512 + 16416 + 4160);
  EXPECT_EQ(encoder.parameter_count(), golden.int_attribute("num_parameters"));
  encoder.to(DType::kFloat64);
  set_formula_weights(golden, encoder);
  Tensor image = golden.get("image").clone().set_requires_grad();
  Tensor out = encoder.forward(image);
  const double out_err = rel_error(out, golden.get("output"));
  EXPECT_LE(out_err, 1e-10);
  sum(out * golden.get("projection")).backward();
  double worst_grad = rel_error(image.grad(), golden.get("grad_image"));
  EXPECT_LE(worst_grad, 1e-8);
  for (auto& [name, p] : encoder.named_parameters()) {
    ASSERT_TRUE(p.grad().defined()) << name;
    const Tensor& moments = golden.get("grad_moments/" + name);
    std::vector<double> g = p.grad().to_vector();
    double s = 0, sq = 0;
    for (double x : g) {
      s += x;
      sq += x * x;
    }
    const double expected_sq = moments.to_vector()[1];
    EXPECT_NEAR(sq, expected_sq, 1e-8 * expected_sq + 1e-20) << name;
    EXPECT_NEAR(s, moments.to_vector()[0], 1e-7 * std::sqrt(expected_sq * g.size()) + 1e-10)
        << name;
    if (golden.contains("grads/" + name)) {
      const double e = rel_error(p.grad(), golden.get("grads/" + name), 1e-6);
      EXPECT_LE(e, 1e-8) << name;
      worst_grad = std::max(worst_grad, e);
    }
  }
  std::printf("[float64] output rel. error %.2e, worst full-gradient rel. error %.2e\n", out_err,
              worst_grad);
}

TEST(ResNet18Encoder, PlainVariantHasNoNormAndKeypointOutput) {
  Rng rng(3);
  ResNet18Encoder plain(ResNet18EncoderOptions{.norm = NormKind::kNone, .feature_dim = 0}, rng);
  EXPECT_EQ(plain.output_dim(), 64);
  EXPECT_THROW(plain.find_tensor("bn1.weight"), UserError);
  EXPECT_NO_THROW(plain.find_tensor("layer2.0.downsample.0.weight"));
  NoGradGuard no_grad;
  Tensor out = plain.forward(Tensor::rand({1, 3, 32, 32}, rng));
  EXPECT_EQ(out.shape(), (Shape{1, 64}));
  for (double v : out.to_vector()) EXPECT_LE(std::abs(v), 1.0);  // keypoints lie in [-1, 1]
}

// A narrower trunk for this machine: every stage's width scales with base_width, so the
// parameter count of the trunk scales with its square.
TEST(ResNet18Encoder, BaseWidthScalesEveryStage) {
  Rng rng(4);
  ResNet18Encoder narrow(ResNet18EncoderOptions{.base_width = 16, .channels_per_group = 4}, rng);
  EXPECT_EQ(narrow.find_tensor("conv1.weight").shape(), (Shape{16, 3, 7, 7}));
  EXPECT_EQ(narrow.find_tensor("layer4.1.conv2.weight").shape(), (Shape{128, 128, 3, 3}));
  // The trunk of torchvision's resnet18 (11,176,512) at a quarter of the width, less the
  // 3-channel stem's share, plus the keypoint conv (128*32 + 32) and the Linear (64*64 + 64).
  const int64_t trunk = narrow.parameter_count() - (128 * 32 + 32) - (64 * 64 + 64);
  EXPECT_NEAR(static_cast<double>(trunk), 11176512.0 / 16, 11176512.0 / 16 * 0.01);
  NoGradGuard no_grad;
  EXPECT_EQ(narrow.forward(Tensor::rand({2, 3, 40, 40}, rng)).shape(), (Shape{2, 64}));
  EXPECT_THROW(ResNet18Encoder(ResNet18EncoderOptions{.base_width = 10}, rng), UserError);
}

}  // namespace
}  // namespace efflow::nn
