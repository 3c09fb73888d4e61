#include "efflow/nn/activation.h"

#include "efflow/tensor/ops.h"

namespace efflow::nn {

Tensor ReLU::forward(const Tensor& x) const { return relu(x); }
Tensor Mish::forward(const Tensor& x) const { return mish(x); }
Tensor SiLU::forward(const Tensor& x) const { return silu(x); }
Tensor Tanh::forward(const Tensor& x) const { return tanh(x); }
Tensor Sigmoid::forward(const Tensor& x) const { return sigmoid(x); }
Tensor Softplus::forward(const Tensor& x) const { return softplus(x); }

}  // namespace efflow::nn
