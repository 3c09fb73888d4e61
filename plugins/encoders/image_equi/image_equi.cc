// Encoder "image_equi": the paper's visual encoder. Per history step:
//   - the rotating camera (a view that turns with the scene, e.g. the birdview; the paper uses
//     the agent view, which turns only approximately) through a C_N-equivariant ResNet
//     (equi/resnet.h) -> trunk_out_fields regular fields;
//   - each plain camera (the eye-in-hand view, which a rotation of the scene does not change)
//     through a ResNet-18 (nn/resnet_encoder.h) -> an invariant vector (trivial fields);
//   - the proprioception typed as the state encoder types it (planar vectors as rho_1, z and
//     gripper as rho_0).
// All steps' fields are joined and fused by one equivariant linear map into out_fields regular
// fields, the condition of equi_unet1d (field-major, as state_equi's).
#include "efflow/equi/equi_linear.h"
#include "efflow/equi/resnet.h"
#include "efflow/nn/resnet_encoder.h"
#include "efflow/policy/encoder.h"
#include "efflow/registry/plugin_abi.h"
#include "efflow/tensor/ops.h"

namespace efflow {
namespace {

class ImageEquiEncoder : public Encoder {
 public:
  explicit ImageEquiEncoder(const Params& p)
      : rotating_camera_(p.get_string("rotating_camera")),
        plain_cameras_(p.get_string_list("plain_cameras")),
        requested_keys_(p.get_string_list("keys")),
        group_order_(p.get_int("group_order")),
        out_fields_(p.get_int("out_fields")) {
    trunk_.stage_fields = p.get_int_list("stage_fields");
    trunk_.blocks_per_stage = p.get_int("blocks_per_stage");
    trunk_.out_fields = p.get_int("trunk_out_fields");
    trunk_.fields_per_group = p.get_int("fields_per_group");
    plain_.base_width = p.get_int("plain_base_width");
    plain_.feature_dim = p.get_int("plain_feature_dim");
    plain_.channels_per_group = p.get_int("plain_channels_per_group");
    if (plain_.base_width % plain_.channels_per_group != 0) {
      throw UserError("plain_channels_per_group: expected a divisor of plain_base_width " +
                      std::to_string(plain_.base_width) + ", got " +
                      std::to_string(plain_.channels_per_group));
    }
    for (int64_t f : trunk_.stage_fields) {
      if (f % trunk_.fields_per_group != 0) {
        throw UserError("stage_fields: expected multiples of fields_per_group " +
                        std::to_string(trunk_.fields_per_group) + ", got " + std::to_string(f));
      }
    }
  }
  std::string type_name() const override { return "ImageEquiEncoder"; }

  void build(const PolicyShapes& shapes, Rng& rng) override {
    EFFLOW_CHECK(!fuse_) << "image_equi encoder: build() called twice";
    obs_horizon_ = shapes.obs_horizon;
    const equi::CyclicGroup group(static_cast<int>(group_order_));
    select_observation_keys(shapes, {rotating_camera_}, /*images=*/true, "rotating_camera");
    const Shape& rotating = shapes.observations.at(rotating_camera_).shape;  // [3, S, S]
    if (rotating.size() != 3 || rotating[0] != 3 || rotating[1] != rotating[2]) {
      throw UserError("rotating_camera: '" + rotating_camera_ + "' has patches of shape " +
                      shape_string(rotating) +
                      ", expected square [3, S, S] (a rotation maps only a square onto itself)");
    }
    trunk_net_ = register_module(
        "rotating", std::make_shared<equi::EquiResNet>(group, rotating[1], trunk_, rng));
    const bool every_other = plain_cameras_.empty();
    plain_cameras_ =
        select_observation_keys(shapes, plain_cameras_, /*images=*/true, "plain_cameras");
    if (every_other) std::erase(plain_cameras_, rotating_camera_);  // [] = the other images
    for (const std::string& camera : plain_cameras_) {
      if (camera == rotating_camera_) {
        throw UserError("plain_cameras: '" + camera + "' is already the rotating camera");
      }
      const Shape& s = shapes.observations.at(camera).shape;
      if (s.size() != 3 || s[0] != 3 || s[1] < 32 || s[2] < 32) {
        throw UserError("plain_cameras: '" + camera + "' has patches of shape " + shape_string(s) +
                        ", expected [3, H, W] with H, W >= 32");
      }
      plain_nets_.push_back(
          register_module(camera, std::make_shared<nn::ResNet18Encoder>(plain_, rng)));
    }
    keys_ = select_observation_keys(shapes, requested_keys_, /*images=*/false, "keys");
    if (!keys_.empty()) {
      TypedObservations typed = type_observations(shapes, keys_, group, "image_equi");
      key_shapes_ = std::move(typed.key_shapes);
      step_dim_ = typed.step_dim;
      flat_index_ = std::move(typed.flat_index);
      proprio_type_ = std::make_unique<equi::FieldType>(typed.type);
    }
    // Per step: the trunk's regular fields, then each plain camera's invariant features.
    step_type_ = std::make_unique<equi::FieldType>(
        trunk_net_->out_type() +
        equi::FieldType::trivial(group,
                                 static_cast<int64_t>(plain_nets_.size()) * plain_.feature_dim));
    std::vector<equi::Representation> reps;
    for (int64_t s = 0; s < obs_horizon_; ++s) {
      for (const auto& r : step_type_->representations()) reps.push_back(r);
    }
    if (proprio_type_) {
      for (const auto& r : proprio_type_->representations()) reps.push_back(r);
    }
    fuse_ = register_module("fuse", std::make_shared<equi::EquiLinear>(
                                        equi::FieldType(group, std::move(reps)),
                                        equi::FieldType::regular(group, out_fields_), rng));
  }

  ConditionSpec condition_spec() const override {
    EFFLOW_CHECK(fuse_) << "image_equi encoder: condition_spec() before build()";
    return {out_fields_ * group_order_, group_order_};
  }

  Tensor forward(const TensorDict& observations) const override {
    EFFLOW_CHECK(fuse_) << "image_equi encoder: forward() before build()";
    const Tensor& rotating = image(observations, rotating_camera_);
    const int64_t batch = rotating.size(0), steps = batch * obs_horizon_;
    auto per_step = [&](const Tensor& x) {  // [B, To, 3, H, W] -> [B * To, 3, H, W]
      return reshape(x, {steps, x.size(2), x.size(3), x.size(4)});
    };
    std::vector<Tensor> step_parts = {
        trunk_net_->forward(equi::GeometricTensor(per_step(rotating), trunk_net_->in_type(), 1))
            .tensor()};
    for (size_t c = 0; c < plain_nets_.size(); ++c)
      step_parts.push_back(
          plain_nets_[c]->forward(per_step(image(observations, plain_cameras_[c]))));
    const Tensor step_features =
        step_parts.size() == 1 ? step_parts.front() : concat(step_parts, 1);  // [B*To, step]
    std::vector<Tensor> parts = {reshape(step_features, {batch, -1})};
    if (proprio_type_) {
      const Tensor low_dim =
          gather_observation_steps(observations, keys_, key_shapes_, obs_horizon_, "image_equi");
      parts.push_back(
          index_select(reshape(low_dim, {batch, obs_horizon_ * step_dim_}), 1, flat_index_));
    }
    const Tensor joined = parts.size() == 1 ? parts.front() : concat(parts, 1);
    return fuse_->forward_tensor(joined);
  }

 private:
  const Tensor& image(const TensorDict& observations, const std::string& key) const {
    auto it = observations.find(key);
    if (it == observations.end()) {
      throw UserError("image_equi: observation '" + key + "' is missing");
    }
    const Tensor& x = it->second;
    if (x.dim() != 5 || x.size(1) != obs_horizon_ || x.size(2) != 3) {
      throw UserError("image_equi: '" + key + "' is " + shape_string(x.shape()) +
                      ", expected [B, " + std::to_string(obs_horizon_) + ", 3, H, W]");
    }
    return x;
  }

  std::string rotating_camera_;
  std::vector<std::string> plain_cameras_, requested_keys_;
  int64_t group_order_, out_fields_;
  equi::EquiResNetOptions trunk_;
  nn::ResNet18EncoderOptions plain_;
  int64_t obs_horizon_ = 0, step_dim_ = 0;
  std::vector<std::string> keys_;
  std::vector<Shape> key_shapes_;
  std::vector<int64_t> flat_index_;
  std::unique_ptr<equi::FieldType> proprio_type_, step_type_;
  std::shared_ptr<equi::EquiResNet> trunk_net_;
  std::vector<std::shared_ptr<nn::ResNet18Encoder>> plain_nets_;
  std::shared_ptr<equi::EquiLinear> fuse_;
};

std::vector<ParamSpec> image_equi_params() {
  return {
      {"rotating_camera", ParamType::kString, std::string("agentview_image"),
       "the image the equivariant trunk sees (square patches); the birdview turns exactly with "
       "the scene, the agent view (the paper's choice) only approximately"},
      {"plain_cameras", ParamType::kStringList,
       std::vector<std::string>{"robot0_eye_in_hand_image"},
       "images encoded into invariant features by a plain ResNet-18 (the eye-in-hand view; [] "
       "= every image but the rotating camera)"},
      {"keys", ParamType::kStringList, std::vector<std::string>{},
       "low-dim observations (proprioception), typed by the task's symmetry ([] = every "
       "low-dim key)"},
      {"group_order", ParamType::kInt, int64_t{8}, "N of the rotation group C_N (paper: 8)",
       ParamDomain::between(1, 64)},
      {"stage_fields", ParamType::kIntList, std::vector<int64_t>{4, 8, 16, 32},
       "regular fields of each stage of the equivariant trunk (each stage halves the image)",
       ParamDomain::at_least(1).and_at_most(4096)},
      {"blocks_per_stage", ParamType::kInt, int64_t{2}, "basic blocks per stage (ResNet-18: 2)",
       ParamDomain::between(1, 64)},
      {"trunk_out_fields", ParamType::kInt, int64_t{32},
       "regular fields the trunk gives per step (paper: 256)",
       ParamDomain::at_least(1).and_at_most(65536)},
      {"fields_per_group", ParamType::kInt, int64_t{2}, "GroupNorm: fields per group in the trunk",
       ParamDomain::between(1, 4096)},
      {"plain_base_width", ParamType::kInt, int64_t{16},
       "plain ResNet-18 channels of the stem and stage 1 (torchvision: 64)",
       ParamDomain::at_least(1).and_at_most(1024)},
      {"plain_feature_dim", ParamType::kInt, int64_t{64},
       "invariant features per plain camera and step (paper: 256)",
       ParamDomain::at_least(1).and_at_most(65536)},
      {"plain_channels_per_group", ParamType::kInt, int64_t{8},
       "plain ResNet: GroupNorm groups = channels / channels_per_group",
       ParamDomain::at_least(1).and_at_most(1024)},
      {"out_fields", ParamType::kInt, int64_t{16},
       "regular fields of the condition (its dim is out_fields * group_order; paper: 256)",
       ParamDomain::at_least(1).and_at_most(65536)},
  };
}

}  // namespace
}  // namespace efflow

EFFLOW_PLUGIN_LIBRARY("encoder_image_equi", "0.1.0",
                      efflow::plugin_entry<efflow::Encoder>(
                          "image_equi",
                          "the paper's encoder: a C_N-equivariant ResNet on the rotating camera, a "
                          "ResNet-18 on the eye-in-hand camera, typed proprioception, fused "
                          "equivariantly",
                          efflow::image_equi_params(),
                          [](const efflow::Params& p) { return new efflow::ImageEquiEncoder(p); }))
