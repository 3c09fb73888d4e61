// Encoder: observation history -> condition vector. Plugins of kind "encoder".
#pragma once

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

}  // namespace efflow
