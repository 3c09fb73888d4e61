// Encoder "image_cnn": Diffusion Policy's visual encoder (robomimic's ObservationEncoder as DP
// configures it). One ResNet-18 per camera (GroupNorm in place of BatchNorm, a spatial-softmax
// head and a Linear to feature_dim; nn/resnet_encoder.h) runs on every step of the history;
// each step's camera features are joined with that step's low-dim observations, and the steps
// are flattened: [B, To * (cameras * feature_dim + low-dim size)], the UNet's global condition.
// The patches come from the data (data.image_crop: a random crop when training, the centre when
// evaluating), so the encoder itself is the same function in both.
#include <algorithm>

#include "efflow/nn/resnet_encoder.h"
#include "efflow/policy/encoder.h"
#include "efflow/registry/plugin_abi.h"
#include "efflow/tensor/ops.h"

namespace efflow {
namespace {

class ImageCnnEncoder : public Encoder {
 public:
  explicit ImageCnnEncoder(const Params& p)
      : requested_cameras_(p.get_string_list("cameras")),
        requested_keys_(p.get_string_list("keys")) {
    resnet_.base_width = p.get_int("base_width");
    resnet_.feature_dim = p.get_int("feature_dim");
    resnet_.num_keypoints = p.get_int("num_keypoints");
    resnet_.norm = p.get_string("norm") == "group" ? nn::NormKind::kGroup : nn::NormKind::kNone;
    resnet_.channels_per_group = p.get_int("channels_per_group");
    if (resnet_.norm == nn::NormKind::kGroup && resnet_.base_width % resnet_.channels_per_group) {
      throw UserError("channels_per_group: expected a divisor of base_width " +
                      std::to_string(resnet_.base_width) + ", got " +
                      std::to_string(resnet_.channels_per_group));
    }
  }
  std::string type_name() const override { return "ImageCnnEncoder"; }

  void build(const PolicyShapes& shapes, Rng& rng) override {
    EFFLOW_CHECK(!built_) << "image_cnn encoder: build() called twice";
    built_ = true;
    obs_horizon_ = shapes.obs_horizon;
    cameras_ = select_observation_keys(shapes, requested_cameras_, /*images=*/true, "cameras");
    if (cameras_.empty()) {
      throw UserError("cameras: the data has no image observations (set data.cameras)");
    }
    for (const std::string& key : cameras_) {
      const Shape& s = shapes.observations.at(key).shape;  // [3, H, W]
      if (s.size() != 3 || s[0] != 3 || s[1] < 32 || s[2] < 32) {
        throw UserError("cameras: '" + key + "' has patches of shape " + shape_string(s) +
                        ", expected [3, H, W] with H, W >= 32 (data.image_crop)");
      }
      nets_.push_back(register_module(key, std::make_shared<nn::ResNet18Encoder>(resnet_, rng)));
    }
    keys_ = select_observation_keys(shapes, requested_keys_, /*images=*/false, "keys");
    for (const std::string& key : keys_) {
      key_shapes_.push_back(shapes.observations.at(key).shape);
      low_dim_size_ += shape_numel(key_shapes_.back());
    }
    step_dim_ = static_cast<int64_t>(nets_.size()) * nets_.front()->output_dim() + low_dim_size_;
  }

  ConditionSpec condition_spec() const override {
    EFFLOW_CHECK(built_) << "image_cnn encoder: condition_spec() before build()";
    return {obs_horizon_ * step_dim_, 1};
  }

  Tensor forward(const TensorDict& observations) const override {
    EFFLOW_CHECK(built_) << "image_cnn encoder: forward() before build()";
    std::vector<Tensor> parts;
    int64_t batch = -1;
    for (size_t c = 0; c < cameras_.size(); ++c) {
      auto it = observations.find(cameras_[c]);
      if (it == observations.end()) {
        throw UserError("image_cnn: observation '" + cameras_[c] + "' is missing");
      }
      const Tensor& x = it->second;  // [B, To, 3, H, W]
      if (x.dim() != 5 || x.size(1) != obs_horizon_) {
        throw UserError("image_cnn: '" + cameras_[c] + "' is " + shape_string(x.shape()) +
                        ", expected [B, " + std::to_string(obs_horizon_) + ", 3, H, W]");
      }
      batch = x.size(0);
      const Tensor features =
          nets_[c]->forward(reshape(x, {batch * obs_horizon_, x.size(2), x.size(3), x.size(4)}));
      parts.push_back(reshape(features, {batch, obs_horizon_, features.size(1)}));
    }
    if (!keys_.empty()) {
      parts.push_back(
          gather_observation_steps(observations, keys_, key_shapes_, obs_horizon_, "image_cnn"));
    }
    const Tensor steps = parts.size() == 1 ? parts.front() : concat(parts, 2);
    return reshape(steps, {batch, obs_horizon_ * step_dim_});
  }

 private:
  std::vector<std::string> requested_cameras_, requested_keys_;
  nn::ResNet18EncoderOptions resnet_;
  bool built_ = false;
  int64_t obs_horizon_ = 0, low_dim_size_ = 0, step_dim_ = 0;
  std::vector<std::string> cameras_, keys_;
  std::vector<Shape> key_shapes_;
  std::vector<std::shared_ptr<nn::ResNet18Encoder>> nets_;
};

std::vector<ParamSpec> image_cnn_params() {
  return {
      {"cameras", ParamType::kStringList, std::vector<std::string>{},
       "image observations to encode, e.g. [agentview_image] ([] = every image of the data)"},
      {"keys", ParamType::kStringList, std::vector<std::string>{},
       "low-dim observations joined with the image features ([] = every low-dim key)"},
      {"base_width", ParamType::kInt, int64_t{64},
       "ResNet-18 channels of the stem and stage 1, doubled at each later stage (64: "
       "torchvision's)",
       ParamDomain::at_least(1).and_at_most(1024)},
      {"feature_dim", ParamType::kInt, int64_t{64}, "features per camera and step",
       ParamDomain::at_least(1).and_at_most(65536)},
      {"num_keypoints", ParamType::kInt, int64_t{32}, "spatial-softmax keypoints",
       ParamDomain::at_least(1).and_at_most(4096)},
      {"norm", ParamType::kString, std::string("group"),
       "normalisation in the ResNet: group (Diffusion Policy) or none (EquiDiff's code)",
       ParamDomain::one_of({"group", "none"})},
      {"channels_per_group", ParamType::kInt, int64_t{16},
       "GroupNorm groups = channels / channels_per_group",
       ParamDomain::at_least(1).and_at_most(1024)},
  };
}

}  // namespace
}  // namespace efflow

EFFLOW_PLUGIN_LIBRARY("encoder_image_cnn", "0.1.0",
                      efflow::plugin_entry<efflow::Encoder>(
                          "image_cnn",
                          "Diffusion Policy's visual encoder: a ResNet-18 per camera joined with "
                          "the low-dim observations",
                          efflow::image_cnn_params(),
                          [](const efflow::Params& p) { return new efflow::ImageCnnEncoder(p); }))
