#include "efflow/nn/resnet_encoder.h"

#include "efflow/nn/activation.h"
#include "efflow/nn/normalization.h"
#include "efflow/nn/sequential.h"
#include "efflow/tensor/ops.h"

namespace efflow::nn {
namespace {
std::shared_ptr<UnaryModule> make_norm(const ResNet18EncoderOptions& o, int64_t channels) {
  if (o.norm == NormKind::kNone) return std::make_shared<Identity>();
  return std::make_shared<GroupNorm>(channels / o.channels_per_group, channels);
}
}  // namespace

// torchvision's BasicBlock: conv3x3(stride) -> norm -> relu -> conv3x3 -> norm, plus the input
// (through a strided 1x1 conv + norm when the shape changes), then relu.
class ResNet18Encoder::BasicBlock : public Module {
 public:
  BasicBlock(int64_t in, int64_t out, int64_t stride, const ResNet18EncoderOptions& o, Rng& rng) {
    const Conv2dOptions conv3 = {.stride = {stride, stride}, .padding = {1, 1}};
    conv1_ =
        register_module("conv1", std::make_shared<Conv2d>(in, out, std::array<int64_t, 2>{3, 3},
                                                          rng, conv3, /*bias=*/false));
    if (o.norm != NormKind::kNone) bn1_ = register_module("bn1", make_norm(o, out));
    conv2_ = register_module("conv2",
                             std::make_shared<Conv2d>(out, out, std::array<int64_t, 2>{3, 3}, rng,
                                                      Conv2dOptions{.padding = {1, 1}}, false));
    if (o.norm != NormKind::kNone) bn2_ = register_module("bn2", make_norm(o, out));
    if (stride != 1 || in != out) {
      auto downsample = register_module("downsample", std::make_shared<Sequential>());
      downsample->push_back(std::make_shared<Conv2d>(in, out, std::array<int64_t, 2>{1, 1}, rng,
                                                     Conv2dOptions{.stride = {stride, stride}},
                                                     false));
      if (o.norm != NormKind::kNone) downsample->push_back(make_norm(o, out));
      downsample_ = downsample;
    }
  }
  std::string type_name() const override { return "BasicBlock"; }
  Tensor forward(const Tensor& x) const {
    Tensor out = conv1_->forward(x);
    if (bn1_) out = bn1_->forward(out);
    out = conv2_->forward(relu(out));
    if (bn2_) out = bn2_->forward(out);
    return relu(out + (downsample_ ? downsample_->forward(x) : x));
  }

 private:
  std::shared_ptr<Conv2d> conv1_, conv2_;
  std::shared_ptr<UnaryModule> bn1_, bn2_, downsample_;
};

SpatialSoftmax::SpatialSoftmax(int64_t in_channels, int64_t num_keypoints, Rng& rng,
                               double temperature)
    : num_keypoints_(num_keypoints), temperature_(temperature) {
  if (num_keypoints <= 0 || !(temperature > 0))
    throw UserError("SpatialSoftmax: num_keypoints and temperature must be positive");
  keypoints_ = register_module("nets", std::make_shared<Conv2d>(in_channels, num_keypoints,
                                                                std::array<int64_t, 2>{1, 1}, rng));
}

Tensor SpatialSoftmax::forward(const Tensor& x) const {
  EFFLOW_CHECK(x.dim() == 4) << "SpatialSoftmax: input must be [B, C, H, W], got "
                             << shape_string(x.shape());
  const int64_t batch = x.size(0), h = x.size(2), w = x.size(3);
  Tensor maps = reshape(keypoints_->forward(x), {batch * num_keypoints_, h * w});
  if (temperature_ != 1.0) maps = maps * (1.0 / temperature_);
  Tensor attention = softmax(maps, 1);
  // Pixel coordinates [H*W, 2]: (x, y) as numpy.linspace(-1, 1, n) along width and height.
  std::vector<double> grid(static_cast<size_t>(h * w * 2));
  auto lin = [](int64_t i, int64_t n) { return n > 1 ? -1.0 + 2.0 * i / (n - 1) : -1.0; };
  for (int64_t i = 0; i < h; ++i)
    for (int64_t j = 0; j < w; ++j) {
      grid[2 * (i * w + j)] = lin(j, w);
      grid[2 * (i * w + j) + 1] = lin(i, h);
    }
  Tensor positions = Tensor::from_vector({h * w, 2}, std::span<const double>(grid));
  if (x.dtype() != DType::kFloat64) positions = positions.to(x.dtype());
  return reshape(matmul(attention, positions), {batch, num_keypoints_ * 2});
}

ResNet18Encoder::ResNet18Encoder(const ResNet18EncoderOptions& options, Rng& rng)
    : options_(options) {
  const auto& o = options_;
  if (o.input_channels <= 0) throw UserError("ResNet18Encoder: input_channels must be positive");
  const int64_t base = o.base_width;
  if (base <= 0) throw UserError("ResNet18Encoder: base_width must be positive");
  if (o.norm == NormKind::kGroup && (o.channels_per_group <= 0 || base % o.channels_per_group != 0))
    throw UserError("ResNet18Encoder: channels_per_group must divide base_width " +
                    std::to_string(base) + ", got " + std::to_string(o.channels_per_group));
  if (o.feature_dim < 0) throw UserError("ResNet18Encoder: feature_dim must be >= 0");
  conv1_ = register_module(
      "conv1", std::make_shared<Conv2d>(o.input_channels, base, std::array<int64_t, 2>{7, 7}, rng,
                                        Conv2dOptions{.stride = {2, 2}, .padding = {3, 3}}, false));
  if (o.norm != NormKind::kNone) norm1_ = register_module("bn1", make_norm(o, base));
  const int64_t widths[4] = {base, 2 * base, 4 * base, 8 * base};
  int64_t in = base;
  for (int stage = 0; stage < 4; ++stage) {
    auto layer =
        register_module("layer" + std::to_string(stage + 1), std::make_shared<ModuleList>());
    for (int b = 0; b < 2; ++b) {
      const int64_t stride = (stage > 0 && b == 0) ? 2 : 1;
      blocks_.push_back(
          layer->push_back(std::make_shared<BasicBlock>(in, widths[stage], stride, o, rng)));
      in = widths[stage];
    }
  }
  spatial_softmax_ = register_module(
      "spatial_softmax",
      std::make_shared<SpatialSoftmax>(8 * base, o.num_keypoints, rng, o.temperature));
  if (o.feature_dim > 0)
    fc_ = register_module("fc", std::make_shared<Linear>(2 * o.num_keypoints, o.feature_dim, rng));
}

int64_t ResNet18Encoder::output_dim() const {
  return options_.feature_dim > 0 ? options_.feature_dim : 2 * options_.num_keypoints;
}

Tensor ResNet18Encoder::forward(const Tensor& images) const {
  EFFLOW_CHECK(images.dim() == 4 && images.size(1) == options_.input_channels)
      << "ResNet18Encoder: images must be [B, " << options_.input_channels << ", H, W], got "
      << shape_string(images.shape());
  Tensor x = conv1_->forward(images);
  if (norm1_) x = norm1_->forward(x);
  x = max_pool2d(relu(x), Pool2dOptions{.kernel = {3, 3}, .stride = {2, 2}, .padding = {1, 1}});
  for (const auto& block : blocks_) x = block->forward(x);
  x = spatial_softmax_->forward(x);
  return fc_ ? fc_->forward(x) : x;
}

}  // namespace efflow::nn
