// Velocity field "equi_unet1d": the C_N-equivariant UNet of EquiDiff / EfficientFlow
// (core/equi/unet1d.h). Actions are typed by PolicyShapes::action_layout (planar vectors ->
// rho_1, scalars -> rho_0), lifted to regular fields, run through one plain ConditionalUnet1D
// per group element (the group index folded into the batch) and projected back, so the field
// is exactly equivariant: u(g.x, t, g.c) = g.u(x, t, c). The condition must be regular fields
// of the same C_N (an equivariant encoder such as state_equi), or absent.
//
// Scale: action_embed_fields defaults to 16 regular fields for the small reference scale of
// this machine; the paper uses 64 (with down_dims [512, 1024, 2048] and a 128 time embedding).
#include <algorithm>

#include "efflow/equi/unet1d.h"
#include "efflow/nn/activation.h"
#include "efflow/nn/embedding.h"
#include "efflow/nn/linear.h"
#include "efflow/nn/sequential.h"
#include "efflow/policy/velocity_field.h"
#include "efflow/registry/plugin_abi.h"
#include "efflow/tensor/ops.h"

namespace efflow {
namespace {

Tensor as_vector(const Tensor& times) { return times.dim() == 0 ? reshape(times, {1}) : times; }

// PlanarLayout -> field type of C_N with contiguous fields: every planar vector becomes
// planar_vector_type(group) (rho_1 for N >= 3), every scalar a trivial field, in that order.
equi::ActionFieldLayout field_layout(const PlanarLayout& layout, const equi::CyclicGroup& group) {
  std::vector<equi::Representation> reps;
  std::vector<int64_t> field_to_action;
  const equi::FieldType pair = equi::ActionFieldLayout::planar_vector_type(group);
  for (auto [x, y] : layout.vectors) {
    for (const auto& rep : pair.representations()) reps.push_back(rep);
    field_to_action.push_back(x);
    field_to_action.push_back(y);
  }
  for (int64_t s : layout.scalars) {
    reps.push_back(equi::Representation::trivial(group));
    field_to_action.push_back(s);
  }
  return equi::ActionFieldLayout(equi::FieldType(group, std::move(reps)),
                                 std::move(field_to_action));
}

class EquiUnet1dField : public VelocityField {
 public:
  // The ranges of the parameters are declared in equi_unet1d_params(); build() checks what
  // relates them to the task's shapes and the encoder.
  explicit EquiUnet1dField(const Params& p) {
    options_.group_order = static_cast<int>(p.get_int("group_order"));
    options_.action_embed_fields = p.get_int("action_embed_fields");
    options_.down_dims = p.get_int_list("down_dims");
    options_.kernel_size = p.get_int("kernel_size");
    options_.n_groups = p.get_int("n_groups");
    options_.diffusion_step_embed_dim = p.get_int("diffusion_step_embed_dim");
    options_.cond_predict_scale = p.get_bool("cond_predict_scale");
  }
  std::string type_name() const override { return "EquiUnet1dField"; }

  void build(const PolicyShapes& shapes, const ConditionSpec& condition, Rng& rng) override {
    EFFLOW_CHECK(!unet_) << "equi_unet1d field: build() called twice";
    const int64_t n = options_.group_order;
    if (condition.dim > 0 && condition.group_order != n) {
      throw UserError("group_order: " + std::to_string(n) +
                      ", but the encoder's condition has group_order " +
                      std::to_string(condition.group_order) +
                      (condition.group_order == 1
                           ? " (a plain condition; use an equivariant encoder such as state_equi)"
                           : "") +
                      "; the condition must be regular fields of the same group");
    }
    if (condition.dim % n != 0) {
      throw UserError("group_order: the encoder's condition dim " + std::to_string(condition.dim) +
                      " is not a multiple of " + std::to_string(n));
    }
    if (shapes.action_layout.dim() != shapes.action_dim) {
      throw UserError("equi_unet1d: the action layout (" + shapes.action_layout.to_string() +
                      ") does not cover the action dimension " + std::to_string(shapes.action_dim) +
                      "; the task must say how every action entry rotates");
    }
    shapes.action_layout.check_valid();
    const size_t levels = std::max<size_t>(options_.down_dims.size(), 1);
    const int64_t factor = int64_t{1} << (levels - 1);
    if (shapes.horizon % factor != 0) {
      throw UserError("down_dims: the prediction horizon " + std::to_string(shapes.horizon) +
                      " must be divisible by 2^(len(down_dims) - 1) = " + std::to_string(factor) +
                      " (shorten down_dims or change the horizon)");
    }
    options_.cond_fields = condition.dim / n;
    time_scale_ = shapes.time_embedding_scale;
    const equi::CyclicGroup group(options_.group_order);
    try {
      unet_ =
          register_module("unet", std::make_shared<equi::EquiConditionalUnet1D>(
                                      options_, field_layout(shapes.action_layout, group), rng));
    } catch (const UserError& e) {
      throw UserError(std::string("equi_unet1d: ") + e.what());
    }
    if (shapes.second_time) {
      second_time_embedding_ = register_module(
          "second_time_embedding", nn::time_embedding_mlp(options_.diffusion_step_embed_dim, rng));
    }
  }

  Tensor forward(const Tensor& x, const Tensor& t, const Tensor& condition,
                 const Tensor& r) const override {
    EFFLOW_CHECK(unet_) << "equi_unet1d field: forward() before build()";
    // Unconditional tasks: the encoder's condition is undefined or [B, 0]; the UNet takes none.
    const Tensor cond = options_.cond_fields > 0 ? condition : Tensor();
    const Tensor scaled_t = as_vector(t) * time_scale_;
    if (second_time_embedding_) {
      EFFLOW_CHECK(r.defined()) << "equi_unet1d field: built for a second time r, but none given";
      // r is invariant, so its embedding is shared by every group slice like t's.
      return unet_->forward(x, scaled_t, cond,
                            second_time_embedding_->forward(as_vector(r) * time_scale_));
    }
    EFFLOW_CHECK(!r.defined()) << "equi_unet1d field: given a second time r, but built without "
                                  "one (PolicyShapes::second_time was false)";
    return unet_->forward(x, scaled_t, cond);
  }

  bool accepts_second_time() const override { return true; }

 private:
  equi::EquiConditionalUnet1DOptions options_;
  double time_scale_ = 1.0;
  std::shared_ptr<equi::EquiConditionalUnet1D> unet_;
  std::shared_ptr<nn::Sequential> second_time_embedding_;
};

std::vector<ParamSpec> equi_unet1d_params() {
  return {
      {"group_order", ParamType::kInt, int64_t{8}, "N of the rotation group C_N (paper: 8)",
       ParamDomain::between(1, 64)},
      {"action_embed_fields", ParamType::kInt, int64_t{16},
       "regular fields the action is lifted to = UNet channels per group slice (paper: 64)",
       ParamDomain::at_least(1).and_at_most(65536)},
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

EFFLOW_PLUGIN_LIBRARY("field_equi_unet1d", "0.1.0",
                      efflow::plugin_entry<efflow::VelocityField>(
                          "equi_unet1d", "C_N-equivariant UNet (EquiDiff / EfficientFlow)",
                          efflow::equi_unet1d_params(),
                          [](const efflow::Params& p) { return new efflow::EquiUnet1dField(p); }))
