#include "efflow/equi/resnet.h"

#include "efflow/equi/nonlinearity.h"
#include "efflow/nn/sequential.h"

namespace efflow::equi {
namespace {

GeometricTensor relu(const GeometricTensor& x) {
  return GeometricTensor(apply_pointwise(x.tensor(), PointwiseNonlinearity::Function::kReLU),
                         x.type(), x.channel_axis());
}

GeometricTensor pooled(const GeometricTensor& x) {
  return GeometricTensor(symmetric_max_pool(x.tensor()), x.type(), 1);
}

}  // namespace

Tensor symmetric_max_pool(const Tensor& x) {
  EFFLOW_CHECK(x.dim() == 4 && x.size(2) == x.size(3))
      << "symmetric_max_pool: expected a square [B, C, S, S], got " << shape_string(x.shape());
  if (x.size(2) % 2 == 0) return max_pool2d(x, Pool2dOptions{});
  // Padding counts as -inf in max pooling, so the border windows are not biased.
  return max_pool2d(x, Pool2dOptions{.kernel = {3, 3}, .stride = {2, 2}, .padding = {1, 1}});
}

class EquiResNet::BasicBlock : public EquiModule {
 public:
  BasicBlock(const FieldType& in, const FieldType& out, int64_t groups_out, Rng& rng)
      : EquiModule(in, out) {
    const EquiConv2dOptions conv3{.kernel_size = 3, .bias = false};
    conv1_ = register_module("conv1", std::make_shared<EquiConv2d>(in, out, conv3, rng));
    norm1_ = register_module("bn1", std::make_shared<EquiGroupNorm>(out, groups_out));
    conv2_ = register_module("conv2", std::make_shared<EquiConv2d>(out, out, conv3, rng));
    norm2_ = register_module("bn2", std::make_shared<EquiGroupNorm>(out, groups_out));
    if (in != out) {
      downsample_ = register_module(
          "downsample", std::make_shared<EquiConv2d>(
                            in, out, EquiConv2dOptions{.kernel_size = 1, .bias = false}, rng));
      downsample_norm_ =
          register_module("downsample_norm", std::make_shared<EquiGroupNorm>(out, groups_out));
    }
  }
  std::string type_name() const override { return "EquiBasicBlock"; }
  GeometricTensor forward(const GeometricTensor& x) const override {
    check_input(x);
    GeometricTensor y = relu(norm1_->forward(conv1_->forward(x)));
    y = norm2_->forward(conv2_->forward(y));
    const GeometricTensor skip =
        downsample_ ? downsample_norm_->forward(downsample_->forward(x)) : x;
    return relu(add(y, skip));
  }

 private:
  std::shared_ptr<EquiConv2d> conv1_, conv2_, downsample_;
  std::shared_ptr<EquiGroupNorm> norm1_, norm2_, downsample_norm_;
};

EquiResNet::EquiResNet(const CyclicGroup& group, int64_t image_size, const EquiResNetOptions& o,
                       Rng& rng)
    : EquiModule(FieldType::trivial(group, o.input_channels),
                 FieldType::regular(group, o.out_fields)),
      image_size_(image_size) {
  if (o.stage_fields.empty() || o.blocks_per_stage < 1 || o.out_fields < 1 ||
      o.input_channels < 1 || o.fields_per_group < 1) {
    throw UserError(
        "EquiResNet: expected at least one stage, one block per stage, an output field and "
        "an input channel");
  }
  if (o.stem_kernel < 1 || o.stem_kernel % 2 == 0) {
    throw UserError("EquiResNet: the stem kernel must be odd, got " +
                    std::to_string(o.stem_kernel));
  }
  auto groups = [&](int64_t fields) {
    if (fields < 1 || fields % o.fields_per_group != 0) {
      throw UserError("EquiResNet: stage fields must be positive multiples of fields_per_group " +
                      std::to_string(o.fields_per_group) + ", got " + std::to_string(fields));
    }
    return fields / o.fields_per_group;
  };
  // The stem at full resolution, then one halving before every stage.
  int64_t size = image_size;
  const int64_t halvings = static_cast<int64_t>(o.stage_fields.size());
  for (int64_t i = 0; i < halvings; ++i) size = (size + 1) / 2;
  if (image_size < o.stem_kernel || halvings > 30 || image_size < (int64_t{1} << halvings)) {
    throw UserError("EquiResNet: a " + std::to_string(image_size) +
                    "-pixel image is too small for " + std::to_string(halvings) +
                    " stages (each halves it)");
  }
  FieldType current = FieldType::regular(group, o.stage_fields.front());
  stem_ = register_module(
      "conv1",
      std::make_shared<EquiConv2d>(
          in_type(), current, EquiConv2dOptions{.kernel_size = o.stem_kernel, .bias = false}, rng));
  stem_norm_ = register_module(
      "bn1", std::make_shared<EquiGroupNorm>(current, groups(o.stage_fields.front())));
  for (size_t s = 0; s < o.stage_fields.size(); ++s) {
    const FieldType out = FieldType::regular(group, o.stage_fields[s]);
    auto layer =
        register_module("layer" + std::to_string(s + 1), std::make_shared<nn::ModuleList>());
    stages_.emplace_back();
    for (int64_t b = 0; b < o.blocks_per_stage; ++b) {
      stages_.back().push_back(layer->push_back(
          std::make_shared<BasicBlock>(current, out, groups(o.stage_fields[s]), rng)));
      current = out;
    }
  }
  // The head's kernel covers the remaining grid, so the grid must be odd: an even one is
  // halved (exactly, by 2x2 blocks) until it is.
  int64_t grid = size;
  while (grid % 2 == 0) {
    grid /= 2;
    ++head_pools_;
  }
  head_ = register_module(
      "head", std::make_shared<EquiConv2d>(
                  current, out_type(), EquiConv2dOptions{.kernel_size = grid, .padding = 0}, rng));
}

GeometricTensor EquiResNet::forward(const GeometricTensor& x) const {
  check_input(x);
  EFFLOW_CHECK(x.channel_axis() == 1 && x.tensor().dim() == 4 && x.shape()[2] == image_size_ &&
               x.shape()[3] == image_size_)
      << "EquiResNet: expected [B, C, " << image_size_ << ", " << image_size_ << "], got "
      << shape_string(x.shape());
  GeometricTensor y = relu(stem_norm_->forward(stem_->forward(x)));
  for (const auto& stage : stages_) {
    y = pooled(y);
    for (const auto& block : stage) y = block->forward(y);
  }
  for (int64_t i = 0; i < head_pools_; ++i) y = pooled(y);
  const Tensor out = head_->forward(y).tensor();  // [B, out, 1, 1]
  return GeometricTensor(reshape(out, {out.size(0), out.size(1)}), out_type(), -1);
}

}  // namespace efflow::equi
