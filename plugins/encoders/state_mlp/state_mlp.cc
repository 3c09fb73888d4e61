// Encoder "state_mlp": low-dim observations (poses, angles) over the history -> a plain
// condition vector. The chosen keys' per-step features are concatenated (in key order) and
// flattened over the history, [B, To, ...] -> [B, To * sum(dims)], then optionally passed
// through an MLP (Linear -> Mish -> ... -> Linear(output_dim)). Without hidden layers it is the
// identity, as the reference's low-dim policies feed the flattened observation straight into
// the UNet's FiLM. With no low-dim keys (an unconditional task) the condition has dim 0 and
// forward() returns an undefined Tensor, which every field accepts as "no condition".
#include <algorithm>

#include "efflow/nn/activation.h"
#include "efflow/nn/linear.h"
#include "efflow/nn/sequential.h"
#include "efflow/policy/encoder.h"
#include "efflow/registry/plugin_abi.h"
#include "efflow/tensor/ops.h"

namespace efflow {
namespace {

class StateMlpEncoder : public Encoder {
 public:
  explicit StateMlpEncoder(const Params& p)
      : requested_keys_(p.get_string_list("keys")),
        hidden_dims_(p.get_int_list("hidden_dims")),
        output_dim_(p.get_int("output_dim")) {
    // hidden_dims entries >= 1 are declared in state_mlp_params(); output_dim matters only
    // with hidden layers, so its check relates the two.
    if (!hidden_dims_.empty() && output_dim_ <= 0) {
      throw UserError("output_dim: expected > 0 with hidden_dims, got " +
                      std::to_string(output_dim_));
    }
  }
  std::string type_name() const override { return "StateMlpEncoder"; }

  void build(const PolicyShapes& shapes, Rng& rng) override {
    EFFLOW_CHECK(!built_) << "state_mlp encoder: build() called twice";
    built_ = true;
    obs_horizon_ = shapes.obs_horizon;
    keys_ = select_observation_keys(shapes, requested_keys_, /*images=*/false, "keys");
    for (const auto& key : keys_) {
      key_shapes_.push_back(shapes.observations.at(key).shape);
      step_dim_ += shape_numel(key_shapes_.back());
    }
    flat_dim_ = obs_horizon_ * step_dim_;
    if (hidden_dims_.empty() || flat_dim_ == 0) {
      output_dim_ = flat_dim_;
      return;
    }
    mlp_ = register_module("mlp", std::make_shared<nn::Sequential>());
    int64_t in = flat_dim_;
    for (int64_t h : hidden_dims_) {
      mlp_->push_back(std::make_shared<nn::Linear>(in, h, rng));
      mlp_->push_back(std::make_shared<nn::Mish>());
      in = h;
    }
    mlp_->push_back(std::make_shared<nn::Linear>(in, output_dim_, rng));
  }

  ConditionSpec condition_spec() const override {
    EFFLOW_CHECK(built_) << "state_mlp encoder: condition_spec() before build()";
    return {output_dim_, 1};
  }

  Tensor forward(const TensorDict& observations) const override {
    EFFLOW_CHECK(built_) << "state_mlp encoder: forward() before build()";
    if (keys_.empty()) return Tensor();
    const Tensor steps =
        gather_observation_steps(observations, keys_, key_shapes_, obs_horizon_, "state_mlp");
    Tensor flat = reshape(steps, {steps.size(0), flat_dim_});
    return mlp_ ? mlp_->forward(flat) : flat;
  }

 private:
  std::vector<std::string> requested_keys_;
  std::vector<int64_t> hidden_dims_;
  int64_t output_dim_;
  bool built_ = false;
  int64_t obs_horizon_ = 0, step_dim_ = 0, flat_dim_ = 0;
  std::vector<std::string> keys_;
  std::vector<Shape> key_shapes_;
  std::shared_ptr<nn::Sequential> mlp_;
};

std::vector<ParamSpec> state_mlp_params() {
  return {
      {"keys", ParamType::kStringList, std::vector<std::string>{},
       "low-dim observation keys to use, in this order ([] = all, sorted by name)"},
      {"hidden_dims", ParamType::kIntList, std::vector<int64_t>{},
       "hidden layer widths of the MLP ([] = no MLP: the flattened observations are the "
       "condition)",
       ParamDomain::at_least(1).and_at_most(65536)},
      {"output_dim", ParamType::kInt, int64_t{64},
       "condition size when hidden_dims is not empty (ignored otherwise)",
       ParamDomain::at_least(1).and_at_most(65536)},
  };
}

}  // namespace
}  // namespace efflow

EFFLOW_PLUGIN_LIBRARY("encoder_state_mlp", "0.1.0",
                      efflow::plugin_entry<efflow::Encoder>(
                          "state_mlp", "flattened low-dim observation history, optional MLP",
                          efflow::state_mlp_params(),
                          [](const efflow::Params& p) { return new efflow::StateMlpEncoder(p); }))
