// EquiGroupNorm: GroupNorm that keeps trivial and regular fields equivariant. The channels are
// split into `num_groups` groups of whole fields (a group boundary never cuts a field), so the
// mean and variance of a group are invariant under the permutation a rotation applies; the
// affine scale and shift are one value per field, shared by its N components (a per-component
// scale would not commute with the permutation). Works on any channel axis: [B, C],
// [B, T, C] (channel last) and [B, C, ...] (channel axis 1).
#pragma once

#include <vector>

#include "efflow/equi/module.h"

namespace efflow::equi {

class EFFLOW_EXPORT EquiGroupNorm : public EquiModule {
 public:
  // Throws UserError when the type has non-permutation fields or the groups would cut fields.
  EquiGroupNorm(const FieldType& type, int64_t num_groups, double eps = 1e-5, bool affine = true);
  std::string type_name() const override { return "EquiGroupNorm"; }
  GeometricTensor forward(const GeometricTensor& x) const override;

  const Tensor& weight() const { return weight_; }  // [num_fields]
  const Tensor& bias() const { return bias_; }      // [num_fields]

 private:
  int64_t num_groups_;
  double eps_;
  Tensor weight_;
  Tensor bias_;
  std::vector<int64_t> field_of_channel_;  // expands per-field affine to channels
};

}  // namespace efflow::equi
