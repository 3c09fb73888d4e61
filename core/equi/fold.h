// The "group index folded into the batch" view of regular fields used by EquiDiff's UNet:
// x [B, ..., C*N] (channel last, C regular fields, component n of field c at channel c*N + n)
// <-> [B*N, ..., C] where slice b*N + n holds component n of every field of sample b. A
// rotation by g moves slice n to slice n + g, so any network applied to every slice with the
// same weights (and no mixing across the batch) is exactly equivariant.
#pragma once

#include "efflow/equi/field_type.h"

namespace efflow::equi {

// x must carry only regular fields on its last axis. Differentiable.
EFFLOW_EXPORT Tensor fold_group_into_batch(const GeometricTensor& x);
// The inverse: folded [B*N, ..., C] -> [B, ..., C*N] typed as C regular fields of `group`.
EFFLOW_EXPORT GeometricTensor unfold_group_from_batch(const Tensor& folded,
                                                      const CyclicGroup& group);
// An invariant per-sample tensor [B, ...] repeated for each slice: [B*N, ...] (e.g. the
// flow time of each sample).
EFFLOW_EXPORT Tensor repeat_for_group(const Tensor& x, const CyclicGroup& group);

}  // namespace efflow::equi
