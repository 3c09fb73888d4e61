#include "efflow/nn/resnet_encoder.h"

#include <gtest/gtest.h>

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

TEST(ResNet18Encoder, ShapesParameterCountAndGradients) {
  Rng rng(2);
  ResNet18Encoder encoder(ResNet18EncoderOptions{}, rng);
  // torchvision's resnet18 without fc: 11,176,512 (GroupNorm has BatchNorm's parameter count);
  // plus the 1x1 keypoint conv (512*32 + 32) and the Linear (64*64 + 64).
  EXPECT_EQ(encoder.parameter_count(), 11176512 + 16416 + 4160);
  EXPECT_NO_THROW(encoder.find_tensor("layer2.0.downsample.0.weight"));
  EXPECT_NO_THROW(encoder.find_tensor("layer4.1.bn2.weight"));
  Tensor images = Tensor::rand({1, 3, 32, 32}, rng);
  Tensor features = encoder.forward(images);
  EXPECT_EQ(features.shape(), (Shape{1, 64}));
  sum(features).backward();
  EXPECT_TRUE(encoder.find_tensor("conv1.weight").grad().defined());

  ResNet18Encoder plain(ResNet18EncoderOptions{.norm = NormKind::kNone, .feature_dim = 0}, rng);
  EXPECT_EQ(plain.output_dim(), 64);
  EXPECT_THROW(plain.find_tensor("bn1.weight"), UserError);
  EXPECT_EQ(plain.forward(images).shape(), (Shape{1, 64}));
}

}  // namespace
}  // namespace efflow::nn
