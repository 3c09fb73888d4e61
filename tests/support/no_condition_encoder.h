// An encoder for unconditional test policies: no observations, no condition (Dc = 0).
#pragma once

#include <string>

#include "efflow/policy/encoder.h"

namespace efflow::test_support {

class NoCondition : public Encoder {
 public:
  std::string type_name() const override { return "NoCondition"; }
  void build(const PolicyShapes&, Rng&) override {}
  ConditionSpec condition_spec() const override { return {0, 1}; }
  Tensor forward(const TensorDict&) const override { return Tensor(); }
};

}  // namespace efflow::test_support
