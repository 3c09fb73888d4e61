// Encoder "state_equi": low-dim observations -> `out_fields` regular fields of C_N, exactly
// equivariant to rotations about the vertical axis. Each key's PlanarLayout types its
// per-step features (planar vectors -> rho_1, scalars -> rho_0); the typed features of all keys
// and history steps are concatenated and lifted by an equivariant MLP
//   EquiLinear(in -> hidden regular) -> ReLU -> ... -> EquiLinear(-> out_fields regular)
// (`layers` EquiLinear maps; ReLU is pointwise on regular fields, hence equivariant). The output
// is the condition of an equivariant field (equi_unet1d): field-major, channel f*N + n is
// component n of field f, as core/equi's regular fields.
#include "efflow/equi/action_layout.h"
#include "efflow/equi/equi_linear.h"
#include "efflow/equi/module.h"
#include "efflow/equi/nonlinearity.h"
#include "efflow/policy/encoder.h"
#include "efflow/registry/plugin_abi.h"
#include "efflow/tensor/ops.h"

namespace efflow {
namespace {

class StateEquiEncoder : public Encoder {
 public:
  explicit StateEquiEncoder(const Params& p)
      : requested_keys_(p.get_string_list("keys")),
        group_order_(p.get_int("group_order")),
        hidden_fields_(p.get_int("hidden_fields")),
        out_fields_(p.get_int("out_fields")),
        layers_(p.get_int("layers")) {}  // ranges declared in state_equi_params()
  std::string type_name() const override { return "StateEquiEncoder"; }

  void build(const PolicyShapes& shapes, Rng& rng) override {
    EFFLOW_CHECK(!net_) << "state_equi encoder: build() called twice";
    obs_horizon_ = shapes.obs_horizon;
    const equi::CyclicGroup group(static_cast<int>(group_order_));
    keys_ = select_observation_keys(shapes, requested_keys_, /*images=*/false, "keys");
    if (keys_.empty()) {
      throw UserError(
          "state_equi: the task has no low-dim observations to encode (use "
          "state_mlp for an unconditional task)");
    }
    TypedObservations typed = type_observations(shapes, keys_, group, "state_equi");
    key_shapes_ = std::move(typed.key_shapes);
    step_dim_ = typed.step_dim;
    flat_index_ = std::move(typed.flat_index);
    const equi::FieldType& in_type = typed.type;
    const equi::FieldType hidden = equi::FieldType::regular(group, hidden_fields_);
    const equi::FieldType out = equi::FieldType::regular(group, out_fields_);
    std::vector<std::shared_ptr<equi::EquiModule>> modules;
    equi::FieldType current = in_type;
    for (int64_t l = 0; l + 1 < layers_; ++l) {
      modules.push_back(std::make_shared<equi::EquiLinear>(current, hidden, rng));
      modules.push_back(std::make_shared<equi::PointwiseNonlinearity>(
          hidden, equi::PointwiseNonlinearity::Function::kReLU));
      current = hidden;
    }
    modules.push_back(std::make_shared<equi::EquiLinear>(current, out, rng));
    net_ = register_module("net", std::make_shared<equi::EquiSequential>(std::move(modules)));
  }

  ConditionSpec condition_spec() const override {
    EFFLOW_CHECK(net_) << "state_equi encoder: condition_spec() before build()";
    return {out_fields_ * group_order_, group_order_};
  }

  Tensor forward(const TensorDict& observations) const override {
    EFFLOW_CHECK(net_) << "state_equi encoder: forward() before build()";
    const Tensor steps =
        gather_observation_steps(observations, keys_, key_shapes_, obs_horizon_, "state_equi");
    const Tensor flat = reshape(steps, {steps.size(0), obs_horizon_ * step_dim_});
    const equi::GeometricTensor typed(index_select(flat, 1, flat_index_), net_->in_type(), -1);
    return net_->forward(typed).tensor();
  }

 private:
  std::vector<std::string> requested_keys_;
  int64_t group_order_, hidden_fields_, out_fields_, layers_;
  int64_t obs_horizon_ = 0, step_dim_ = 0;
  std::vector<std::string> keys_;
  std::vector<Shape> key_shapes_;
  std::vector<int64_t> flat_index_;
  std::shared_ptr<equi::EquiSequential> net_;
};

std::vector<ParamSpec> state_equi_params() {
  return {
      {"keys", ParamType::kStringList, std::vector<std::string>{},
       "low-dim observation keys to use, in this order ([] = all, sorted by name)"},
      {"group_order", ParamType::kInt, int64_t{8}, "N of the rotation group C_N (paper: 8)",
       ParamDomain::between(1, 64)},
      {"hidden_fields", ParamType::kInt, int64_t{32}, "regular fields of each hidden layer",
       ParamDomain::at_least(1).and_at_most(65536)},
      {"out_fields", ParamType::kInt, int64_t{16},
       "regular fields of the condition (its dim is out_fields * group_order)",
       ParamDomain::at_least(1).and_at_most(65536)},
      {"layers", ParamType::kInt, int64_t{2},
       "equivariant linear maps (ReLU between them); 1 = a single linear lift",
       ParamDomain::at_least(1).and_at_most(65536)},
  };
}

}  // namespace
}  // namespace efflow

EFFLOW_PLUGIN_LIBRARY("encoder_state_equi", "0.1.0",
                      efflow::plugin_entry<efflow::Encoder>(
                          "state_equi", "C_N-equivariant MLP on typed low-dim observations",
                          efflow::state_equi_params(),
                          [](const efflow::Params& p) { return new efflow::StateEquiEncoder(p); }))
