// Velocity field "mlp": a plain multilayer perceptron on the flattened action sequence,
//   [x (Tp*Da) ++ time embedding ++ condition] -> Linear -> Mish -> ... -> Linear -> [Tp, Da],
// the simplest field, for toy tasks and as the non-equivariant baseline. The time embedding is
// the reference's: sinusoidal(t * time_embedding_scale, d) -> Linear(d, 4d) -> Mish ->
// Linear(4d, d); with a second time (MeanFlow) r gets its own embedding MLP, summed with t's.
#include "efflow/nn/activation.h"
#include "efflow/nn/embedding.h"
#include "efflow/nn/linear.h"
#include "efflow/nn/sequential.h"
#include "efflow/policy/velocity_field.h"
#include "efflow/registry/plugin_abi.h"
#include "efflow/tensor/ops.h"

namespace efflow {
namespace {

class MlpField : public VelocityField {
 public:
  explicit MlpField(const Params& p)
      : hidden_dims_(p.get_int_list("hidden_dims")), time_dim_(p.get_int("time_embed_dim")) {
    // Entries >= 1 and time_embed_dim >= 4 are declared in mlp_params(); the list's length and
    // the parity are not expressible there.
    if (hidden_dims_.empty()) throw UserError("hidden_dims: expected at least one hidden layer");
    if (time_dim_ % 2 != 0) {
      throw UserError("time_embed_dim: expected an even number, got " + std::to_string(time_dim_));
    }
  }
  std::string type_name() const override { return "MlpField"; }

  void build(const PolicyShapes& shapes, const ConditionSpec& condition, Rng& rng) override {
    EFFLOW_CHECK(!mlp_) << "mlp field: build() called twice";
    horizon_ = shapes.horizon;
    action_dim_ = shapes.action_dim;
    condition_dim_ = condition.dim;
    time_scale_ = shapes.time_embedding_scale;
    time_embedding_ = register_module("time_embedding", nn::time_embedding_mlp(time_dim_, rng));
    if (shapes.second_time) {
      second_time_embedding_ =
          register_module("second_time_embedding", nn::time_embedding_mlp(time_dim_, rng));
    }
    mlp_ = register_module("mlp", std::make_shared<nn::Sequential>());
    int64_t in = horizon_ * action_dim_ + time_dim_ + condition_dim_;
    for (int64_t h : hidden_dims_) {
      mlp_->push_back(std::make_shared<nn::Linear>(in, h, rng));
      mlp_->push_back(std::make_shared<nn::Mish>());
      in = h;
    }
    mlp_->push_back(std::make_shared<nn::Linear>(in, horizon_ * action_dim_, rng));
  }

  Tensor forward(const Tensor& x, const Tensor& t, const Tensor& condition,
                 const Tensor& r) const override {
    EFFLOW_CHECK(mlp_) << "mlp field: forward() before build()";
    EFFLOW_CHECK(x.dim() == 3 && x.size(1) == horizon_ && x.size(2) == action_dim_)
        << "mlp field: x must be [B, " << horizon_ << ", " << action_dim_ << "], got "
        << shape_string(x.shape());
    const int64_t batch = x.size(0);
    Tensor embedding = embed(*time_embedding_, t, batch);
    if (second_time_embedding_) {
      EFFLOW_CHECK(r.defined()) << "mlp field: built for a second time r, but none was given";
      embedding = embedding + embed(*second_time_embedding_, r, batch);
    } else {
      EFFLOW_CHECK(!r.defined()) << "mlp field: given a second time r, but built without one "
                                    "(PolicyShapes::second_time was false)";
    }
    std::vector<Tensor> parts = {reshape(x, {batch, horizon_ * action_dim_}), embedding};
    if (condition_dim_ > 0) {
      EFFLOW_CHECK(condition.defined() && condition.dim() == 2 && condition.size(0) == batch &&
                   condition.size(1) == condition_dim_)
          << "mlp field: condition must be [" << batch << ", " << condition_dim_ << "], got "
          << (condition.defined() ? shape_string(condition.shape()) : "undefined");
      parts.push_back(condition);
    }
    // An unconditional task's encoder gives an undefined (or [B, 0]) condition: nothing to add.
    return reshape(mlp_->forward(concat(parts, 1)), {batch, horizon_, action_dim_});
  }

  bool accepts_second_time() const override { return true; }

 private:
  // times [B], [1] or [] -> [B, time_dim_].
  Tensor embed(const nn::Sequential& mlp, const Tensor& times, int64_t batch) const {
    Tensor s = times.dim() == 0 ? reshape(times, {1}) : times;
    EFFLOW_CHECK(s.dim() == 1 && (s.size(0) == batch || s.size(0) == 1))
        << "mlp field: time must be [" << batch << "] or one value, got "
        << shape_string(times.shape());
    Tensor e = mlp.forward(s * time_scale_);
    return e.size(0) == batch ? e : expand(e, {batch, time_dim_});
  }

  std::vector<int64_t> hidden_dims_;
  int64_t time_dim_;
  int64_t horizon_ = 0, action_dim_ = 0, condition_dim_ = 0;
  double time_scale_ = 1.0;
  std::shared_ptr<nn::Sequential> time_embedding_;
  std::shared_ptr<nn::Sequential> second_time_embedding_;
  std::shared_ptr<nn::Sequential> mlp_;
};

std::vector<ParamSpec> mlp_params() {
  return {
      {"hidden_dims", ParamType::kIntList, std::vector<int64_t>{256, 256, 256},
       "widths of the hidden layers (Mish after each)",
       ParamDomain::at_least(1).and_at_most(65536)},
      {"time_embed_dim", ParamType::kInt, int64_t{64},
       "even size d of the time embedding: sinusoid(d) -> Linear(d, 4d) -> Mish -> Linear(4d, d)",
       ParamDomain::at_least(4).and_at_most(65536)},
  };
}

}  // namespace
}  // namespace efflow

EFFLOW_PLUGIN_LIBRARY("field_mlp", "0.1.0",
                      efflow::plugin_entry<efflow::VelocityField>(
                          "mlp", "MLP on the flattened action sequence (plain, not equivariant)",
                          efflow::mlp_params(),
                          [](const efflow::Params& p) { return new efflow::MlpField(p); }))
