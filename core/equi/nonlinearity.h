// Pointwise nonlinearities on fields whose group action only permutes channels (trivial and
// regular fields): applying f to every channel commutes with a permutation, so ReLU, Mish, ...
// are exactly equivariant there. Irreps (rotating 2-D vectors) are refused: a pointwise
// nonlinearity does not commute with a rotation.
#pragma once

#include "efflow/equi/module.h"

namespace efflow::equi {

class EFFLOW_EXPORT PointwiseNonlinearity : public EquiModule {
 public:
  enum class Function { kReLU, kMish, kSiLU, kTanh, kSigmoid };
  // Throws UserError unless every field of `type` is trivial or regular.
  PointwiseNonlinearity(const FieldType& type, Function function);
  std::string type_name() const override { return "PointwiseNonlinearity"; }
  GeometricTensor forward(const GeometricTensor& x) const override;
  Function function() const { return function_; }

 private:
  Function function_;
};

// The function itself on a plain tensor.
EFFLOW_EXPORT Tensor apply_pointwise(const Tensor& x, PointwiseNonlinearity::Function function);

}  // namespace efflow::equi
