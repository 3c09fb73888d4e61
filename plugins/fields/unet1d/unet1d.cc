// Velocity field "unet1d": Diffusion Policy's ConditionalUnet1D (core/nn) over the action
// sequence, FiLM-conditioned on (time embedding ++ condition). The plain (non-equivariant)
// network of the paper's ablations. Time is multiplied by PolicyShapes::time_embedding_scale
// before the UNet's own sinusoidal embedding; with a second time (MeanFlow) r gets a separate
// embedding MLP of the same form whose output is summed into the UNet's time embedding.
#include <algorithm>

#include "efflow/nn/activation.h"
#include "efflow/nn/conditional_unet1d.h"
#include "efflow/nn/embedding.h"
#include "efflow/nn/linear.h"
#include "efflow/nn/sequential.h"
#include "efflow/policy/velocity_field.h"
#include "efflow/registry/plugin_abi.h"
#include "efflow/tensor/ops.h"

namespace efflow {
namespace {

Tensor as_vector(const Tensor& times) { return times.dim() == 0 ? reshape(times, {1}) : times; }

class Unet1dField : public VelocityField {
 public:
  explicit Unet1dField(const Params& p) {
    options_.down_dims = p.get_int_list("down_dims");
    options_.kernel_size = p.get_int("kernel_size");
    options_.n_groups = p.get_int("n_groups");
    options_.diffusion_step_embed_dim = p.get_int("diffusion_step_embed_dim");
    options_.cond_predict_scale = p.get_bool("cond_predict_scale");
  }
  std::string type_name() const override { return "Unet1dField"; }

  void build(const PolicyShapes& shapes, const ConditionSpec& condition, Rng& rng) override {
    EFFLOW_CHECK(!unet_) << "unet1d field: build() called twice";
    const size_t levels = std::max<size_t>(options_.down_dims.size(), 1);
    const int64_t factor = int64_t{1} << (levels - 1);
    if (shapes.horizon % factor != 0) {
      throw UserError("down_dims: the prediction horizon " + std::to_string(shapes.horizon) +
                      " must be divisible by 2^(len(down_dims) - 1) = " + std::to_string(factor) +
                      " (shorten down_dims or change the horizon)");
    }
    options_.input_dim = shapes.action_dim;
    options_.global_cond_dim = condition.dim;
    time_scale_ = shapes.time_embedding_scale;
    try {
      unet_ = register_module("unet", std::make_shared<nn::ConditionalUnet1D>(options_, rng));
    } catch (const UserError& e) {
      throw UserError(std::string("unet1d: ") + e.what());
    }
    if (shapes.second_time) {
      second_time_embedding_ = register_module(
          "second_time_embedding", nn::time_embedding_mlp(options_.diffusion_step_embed_dim, rng));
    }
  }

  Tensor forward(const Tensor& x, const Tensor& t, const Tensor& condition,
                 const Tensor& r) const override {
    EFFLOW_CHECK(unet_) << "unet1d field: forward() before build()";
    Tensor embedding = unet_->time_embedding(as_vector(t) * time_scale_);
    if (second_time_embedding_) {
      EFFLOW_CHECK(r.defined()) << "unet1d field: built for a second time r, but none was given";
      embedding = embedding + second_time_embedding_->forward(as_vector(r) * time_scale_);
    } else {
      EFFLOW_CHECK(!r.defined()) << "unet1d field: given a second time r, but built without one "
                                    "(PolicyShapes::second_time was false)";
    }
    // Unconditional tasks: the encoder's condition is undefined or [B, 0]; the UNet takes none.
    const Tensor cond = options_.global_cond_dim > 0 ? condition : Tensor();
    return unet_->forward_with_time_embedding(x, embedding, cond);
  }

  bool accepts_second_time() const override { return true; }

 private:
  nn::ConditionalUnet1DOptions options_;
  double time_scale_ = 1.0;
  std::shared_ptr<nn::ConditionalUnet1D> unet_;
  std::shared_ptr<nn::Sequential> second_time_embedding_;
};

std::vector<ParamSpec> unet1d_params() {
  return {
      {"down_dims", ParamType::kIntList, std::vector<int64_t>{64, 128, 256},
       "channels per UNet level (paper scale: [512, 1024, 2048])",
       ParamDomain::at_least(1).and_at_most(65536)},
      {"kernel_size", ParamType::kInt, int64_t{5}, "odd temporal kernel size of the conv blocks",
       ParamDomain::at_least(1).and_at_most(65536)},
      {"n_groups", ParamType::kInt, int64_t{8}, "GroupNorm groups (each of down_dims divisible)",
       ParamDomain::at_least(1).and_at_most(65536)},
      {"diffusion_step_embed_dim", ParamType::kInt, int64_t{64},
       "even size of the time embedding (paper scale: 128)",
       ParamDomain::at_least(4).and_at_most(65536)},
      {"cond_predict_scale", ParamType::kBool, true,
       "FiLM with scale and bias (true) or bias only (false)"},
  };
}

}  // namespace
}  // namespace efflow

EFFLOW_PLUGIN_LIBRARY("field_unet1d", "0.1.0",
                      efflow::plugin_entry<efflow::VelocityField>(
                          "unet1d", "Diffusion Policy's ConditionalUnet1D (plain, not equivariant)",
                          efflow::unet1d_params(),
                          [](const efflow::Params& p) { return new efflow::Unet1dField(p); }))
