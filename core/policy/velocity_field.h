// VelocityField: (x_t [B, Tp, Da], t [B], condition [B, Dc], optional r [B]) -> [B, Tp, Da].
// One interface for flow velocity, DDPM noise prediction and MeanFlow's average velocity.
// Plugins of kind "velocity_field".
#pragma once

#include "efflow/nn/module.h"
#include "efflow/policy/shapes.h"

namespace efflow {

class EFFLOW_EXPORT VelocityField : public nn::Module {
 public:
  static constexpr const char* kKind = "velocity_field";
  // Allocates parameters; `condition` is what the encoder produces.
  virtual void build(const PolicyShapes& shapes, const ConditionSpec& condition, Rng& rng) = 0;
  // t and r are in the objective's time units (the field applies time_embedding_scale).
  // r is undefined unless the objective uses a second time (MeanFlow); a field that has no
  // second time embedding throws InternalError when given one.
  virtual Tensor forward(const Tensor& x, const Tensor& t, const Tensor& condition,
                         const Tensor& r = Tensor()) const = 0;
  virtual bool accepts_second_time() const { return false; }
};

}  // namespace efflow
