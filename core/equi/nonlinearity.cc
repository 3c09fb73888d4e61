#include "efflow/equi/nonlinearity.h"

#include "efflow/tensor/ops.h"

namespace efflow::equi {

PointwiseNonlinearity::PointwiseNonlinearity(const FieldType& type, Function function)
    : EquiModule(type, type), function_(function) {
  if (!type.is_permutation_type()) {
    throw UserError("PointwiseNonlinearity: field type " + type.name() +
                    " has fields that are neither trivial nor regular; a pointwise function "
                    "is not equivariant on them");
  }
}

Tensor apply_pointwise(const Tensor& x, PointwiseNonlinearity::Function function) {
  using F = PointwiseNonlinearity::Function;
  switch (function) {
    case F::kReLU:
      return relu(x);
    case F::kMish:
      return mish(x);
    case F::kSiLU:
      return silu(x);
    case F::kTanh:
      return tanh(x);
    case F::kSigmoid:
      return sigmoid(x);
  }
  throw InternalError("unknown pointwise function");
}

GeometricTensor PointwiseNonlinearity::forward(const GeometricTensor& x) const {
  check_input(x);
  return GeometricTensor(apply_pointwise(x.tensor(), function_), x.type(), x.channel_axis());
}

}  // namespace efflow::equi
