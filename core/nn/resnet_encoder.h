// ResNet18Encoder: an image encoder for the eye-in-hand camera in robomimic's style, a
// ResNet-18 trunk (torchvision layout: conv1 7x7/2, max-pool 3/2, four stages of two basic
// blocks, 64-128-256-512 channels by default, no average pool or fc) followed by a spatial-softmax
// head (a 1x1 conv to K keypoint maps, softmax over positions, expected (x, y) in [-1, 1]) and a
// Linear to the feature size. As in Diffusion Policy, BatchNorm is replaced by GroupNorm with
// channels/16 groups; the reference EquiDiff code uses no norm at all, which NormKind::kNone
// gives. Parameter names follow torchvision ("layer2.0.downsample.0.weight").
#pragma once

#include <memory>
#include <vector>

#include "efflow/nn/conv.h"
#include "efflow/nn/linear.h"
#include "efflow/nn/module.h"

namespace efflow::nn {

enum class NormKind { kGroup, kNone };

// x [B, C, H, W] -> keypoints [B, 2K]: per map, the softmax-weighted mean of the pixel
// coordinates (x across the width, y down the height, both from -1 to 1).
class EFFLOW_EXPORT SpatialSoftmax : public UnaryModule {
 public:
  SpatialSoftmax(int64_t in_channels, int64_t num_keypoints, Rng& rng, double temperature = 1.0);
  std::string type_name() const override { return "SpatialSoftmax"; }
  Tensor forward(const Tensor& x) const override;

 private:
  int64_t num_keypoints_;
  double temperature_;
  std::shared_ptr<Conv2d> keypoints_;
};

struct ResNet18EncoderOptions {
  int64_t input_channels = 3;
  int64_t base_width =
      64;  // channels of the stem and stage 1; stages 2-4 double it (64: torchvision)
  NormKind norm = NormKind::kGroup;
  int64_t channels_per_group = 16;  // GroupNorm groups = channels / channels_per_group
  int64_t num_keypoints = 32;
  double temperature = 1.0;
  int64_t feature_dim = 64;  // 0: no Linear, output the 2K keypoint coordinates
};

class EFFLOW_EXPORT ResNet18Encoder : public UnaryModule {
 public:
  ResNet18Encoder(const ResNet18EncoderOptions& options, Rng& rng);
  std::string type_name() const override { return "ResNet18Encoder"; }
  // images [B, C, H, W] (H, W >= 32) -> [B, output_dim()].
  Tensor forward(const Tensor& images) const override;
  int64_t output_dim() const;

  class BasicBlock;

 private:
  ResNet18EncoderOptions options_;
  std::shared_ptr<Conv2d> conv1_;
  std::shared_ptr<UnaryModule> norm1_;
  std::vector<std::shared_ptr<BasicBlock>> blocks_;
  std::shared_ptr<SpatialSoftmax> spatial_softmax_;
  std::shared_ptr<Linear> fc_;
};

}  // namespace efflow::nn
