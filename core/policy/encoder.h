// Encoder: observation history -> condition vector. Plugins of kind "encoder".
#pragma once

#include <string>
#include <vector>

#include "efflow/equi/field_type.h"
#include "efflow/nn/module.h"
#include "efflow/policy/shapes.h"

namespace efflow {

class EFFLOW_EXPORT Encoder : public nn::Module {
 public:
  static constexpr const char* kKind = "encoder";
  // Allocates parameters for these shapes; called once before forward().
  virtual void build(const PolicyShapes& shapes, Rng& rng) = 0;
  virtual ConditionSpec condition_spec() const = 0;
  // observations: name -> [B, To, ...] (normalised) -> condition [B, condition_spec().dim].
  virtual Tensor forward(const TensorDict& observations) const = 0;
};

// The observation keys an encoder uses: `requested` in its order, or when it is empty every
// image (`images`) or low-dim observation of `shapes`, sorted by name. UserError naming the
// parameter for a key that is not one ("keys: 'x' is not a low-dim observation of this task
// (available: ...)").
EFFLOW_EXPORT std::vector<std::string> select_observation_keys(
    const PolicyShapes& shapes, const std::vector<std::string>& requested, bool images,
    const std::string& param);

// The observations `keys` (each [B, To, key_shapes[i]...]) flattened per step and joined:
// [B, To, sum of the keys' sizes]. UserError naming `encoder` and the key when one is missing
// or has another shape.
EFFLOW_EXPORT Tensor gather_observation_steps(const TensorDict& observations,
                                              const std::vector<std::string>& keys,
                                              const std::vector<Shape>& key_shapes,
                                              int64_t obs_horizon, const std::string& encoder);

// The low-dim observations `keys` typed for an equivariant encoder of C_N: for each history
// step and key, its planar vectors (ActionFieldLayout::planar_vector_type) then its scalars
// (trivial). Channel c of `type` is entry flat_index[c] of the history flattened as
// gather_observation_steps gives it, [B, To * step_dim]. UserError naming `encoder` and the key
// when a key's rotation layout does not cover every entry.
struct TypedObservations {
  equi::FieldType type;
  std::vector<int64_t> flat_index;
  std::vector<Shape> key_shapes;
  int64_t step_dim = 0;
};
EFFLOW_EXPORT TypedObservations type_observations(const PolicyShapes& shapes,
                                                  const std::vector<std::string>& keys,
                                                  const equi::CyclicGroup& group,
                                                  const std::string& encoder);

}  // namespace efflow
