// Global-norm gradient clipping, as torch.nn.utils.clip_grad_norm_ (norm type 2).
#pragma once

#include <vector>

#include "efflow/tensor/tensor.h"
#include "efflow_export.h"

namespace efflow::nn {

// The 2-norm of all gradients together (parameters without a gradient count as zero).
EFFLOW_EXPORT double grad_norm(const std::vector<Tensor>& parameters);
// Scales every gradient by min(1, max_norm / (norm + 1e-6)) and returns the norm before.
EFFLOW_EXPORT double clip_grad_norm(const std::vector<Tensor>& parameters, double max_norm);

}  // namespace efflow::nn
