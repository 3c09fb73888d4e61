// Group pooling: each regular field's N components reduced to one invariant value (max or
// mean), trivial fields passed through. The output is all trivial fields, one per input field,
// in the input's order. Any channel axis.
#pragma once

#include "efflow/equi/module.h"

namespace efflow::equi {

class EFFLOW_EXPORT GroupPooling : public EquiModule {
 public:
  enum class Reduction { kMax, kMean };
  // Throws UserError unless every field is trivial or regular.
  GroupPooling(const FieldType& type, Reduction reduction);
  std::string type_name() const override { return "GroupPooling"; }
  GeometricTensor forward(const GeometricTensor& x) const override;

 private:
  Reduction reduction_;
};

}  // namespace efflow::equi
