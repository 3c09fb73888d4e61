// Differentiable tensor operations. Every op here has a gradient-check case in
// tests/tensor/gradcheck_test.cc. Ops do not promote dtypes: inputs must share one.
//
// Broadcasting of elementwise binary ops follows NumPy: shapes are right-aligned and a
// dimension of 1 stretches to match.
#pragma once

#include <array>
#include <initializer_list>
#include <span>
#include <vector>

#include "efflow/tensor/tensor.h"

namespace efflow {

// The memory order of a batch of sequences, for the ops that take one (conv1d,
// conv_transpose1d, group_norm, film):
//   kBatchFirst      [B, C, T], PyTorch's;
//   kBatchInnermost  [C, T, B]: the layout the direct convolution kernels read (direct_conv.h),
//                    where a kernel tap is one contiguous run of T * B values. A network of
//                    these ops (the UNet) keeps its activations in it from input to output, so
//                    nothing is transposed between two ops.
enum class SequenceLayout { kBatchFirst, kBatchInnermost };

// ---------------------------------------------------------------- elementwise, binary
EFFLOW_EXPORT Tensor add(const Tensor& a, const Tensor& b);
EFFLOW_EXPORT Tensor sub(const Tensor& a, const Tensor& b);
EFFLOW_EXPORT Tensor mul(const Tensor& a, const Tensor& b);
EFFLOW_EXPORT Tensor div(const Tensor& a, const Tensor& b);
EFFLOW_EXPORT Tensor add_scalar(const Tensor& a, double s);
EFFLOW_EXPORT Tensor mul_scalar(const Tensor& a, double s);
EFFLOW_EXPORT Tensor pow(const Tensor& a, double exponent);
// Feature-wise linear modulation: x [B, C, ...] scaled and shifted per sample and channel by
// embed [B, 2C], x * embed[:, :C] + embed[:, C:] broadcast over the trailing dimensions (Diffusion
// Policy's conditioning). One pass forward and one backward, where mul + add took two of each
// and two slices. kBatchInnermost: x [C, T, B], embed still [B, 2C].
EFFLOW_EXPORT Tensor film(const Tensor& x, const Tensor& embed,
                          SequenceLayout layout = SequenceLayout::kBatchFirst);
EFFLOW_EXPORT Tensor maximum(const Tensor& a, const Tensor& b);  // grad to the larger
EFFLOW_EXPORT Tensor minimum(const Tensor& a, const Tensor& b);

inline Tensor operator+(const Tensor& a, const Tensor& b) { return add(a, b); }
inline Tensor operator-(const Tensor& a, const Tensor& b) { return sub(a, b); }
inline Tensor operator*(const Tensor& a, const Tensor& b) { return mul(a, b); }
inline Tensor operator/(const Tensor& a, const Tensor& b) { return div(a, b); }
inline Tensor operator+(const Tensor& a, double s) { return add_scalar(a, s); }
inline Tensor operator+(double s, const Tensor& a) { return add_scalar(a, s); }
inline Tensor operator-(const Tensor& a, double s) { return add_scalar(a, -s); }
EFFLOW_EXPORT Tensor operator-(double s, const Tensor& a);
inline Tensor operator*(const Tensor& a, double s) { return mul_scalar(a, s); }
inline Tensor operator*(double s, const Tensor& a) { return mul_scalar(a, s); }
inline Tensor operator/(const Tensor& a, double s) { return mul_scalar(a, 1.0 / s); }

// ---------------------------------------------------------------- elementwise, unary
EFFLOW_EXPORT Tensor neg(const Tensor& a);
inline Tensor operator-(const Tensor& a) { return neg(a); }
EFFLOW_EXPORT Tensor exp(const Tensor& a);
EFFLOW_EXPORT Tensor log(const Tensor& a);
EFFLOW_EXPORT Tensor sqrt(const Tensor& a);
EFFLOW_EXPORT Tensor abs(const Tensor& a);  // kink at 0: gradient 0 there
EFFLOW_EXPORT Tensor square(const Tensor& a);
EFFLOW_EXPORT Tensor sin(const Tensor& a);
EFFLOW_EXPORT Tensor cos(const Tensor& a);
EFFLOW_EXPORT Tensor clamp(const Tensor& a, double low, double high);  // grad 0 outside
EFFLOW_EXPORT Tensor relu(const Tensor& a);
EFFLOW_EXPORT Tensor mish(const Tensor& a);  // x * tanh(softplus(x))
EFFLOW_EXPORT Tensor silu(const Tensor& a);  // x * sigmoid(x)
EFFLOW_EXPORT Tensor tanh(const Tensor& a);
EFFLOW_EXPORT Tensor sigmoid(const Tensor& a);
EFFLOW_EXPORT Tensor softplus(const Tensor& a);  // log(1 + exp(x)), stable

// ---------------------------------------------------------------- reductions
EFFLOW_EXPORT Tensor sum(const Tensor& a);  // all elements -> shape []
EFFLOW_EXPORT Tensor sum(const Tensor& a, const std::vector<int64_t>& axes, bool keepdim = false);
EFFLOW_EXPORT Tensor mean(const Tensor& a);
EFFLOW_EXPORT Tensor mean(const Tensor& a, const std::vector<int64_t>& axes, bool keepdim = false);
// Maximum over one axis; the gradient flows to the first maximal element.
EFFLOW_EXPORT Tensor max(const Tensor& a, int64_t axis, bool keepdim = false);
EFFLOW_EXPORT Tensor softmax(const Tensor& a, int64_t axis);
EFFLOW_EXPORT Tensor log_softmax(const Tensor& a, int64_t axis);
EFFLOW_EXPORT Tensor logsumexp(const Tensor& a, int64_t axis, bool keepdim = false);

// ---------------------------------------------------------------- linear algebra
// [n, k] x [k, m] -> [n, m]; [b, n, k] x [b, k, m] -> [b, n, m]; [..., n, k] x [k, m].
EFFLOW_EXPORT Tensor matmul(const Tensor& a, const Tensor& b);
EFFLOW_EXPORT Tensor bmm(const Tensor& a, const Tensor& b);  // [b, n, k] x [b, k, m]
// x [..., in] times weight [out, in] transposed, plus bias [out] (may be undefined).
EFFLOW_EXPORT Tensor linear(const Tensor& x, const Tensor& weight, const Tensor& bias);

// ---------------------------------------------------------------- shape
EFFLOW_EXPORT Tensor reshape(const Tensor& a, const Shape& shape);  // one -1 allowed
EFFLOW_EXPORT Tensor flatten(const Tensor& a, int64_t start_axis = 0, int64_t end_axis = -1);
EFFLOW_EXPORT Tensor unsqueeze(const Tensor& a, int64_t axis);
EFFLOW_EXPORT Tensor squeeze(const Tensor& a, int64_t axis);
EFFLOW_EXPORT Tensor permute(const Tensor& a, const Shape& order);
EFFLOW_EXPORT Tensor transpose(const Tensor& a, int64_t axis0, int64_t axis1);
// Elements start, start+step, ... < end along `axis` (end clipped to the size).
EFFLOW_EXPORT Tensor slice(const Tensor& a, int64_t axis, int64_t start, int64_t end,
                           int64_t step = 1);
// Any contiguous list of parts; a braced list ({a, b}) builds no vector.
EFFLOW_EXPORT Tensor concat(std::span<const Tensor> parts, int64_t axis);
inline Tensor concat(std::initializer_list<Tensor> parts, int64_t axis) {
  return concat(std::span<const Tensor>(parts.begin(), parts.size()), axis);
}
EFFLOW_EXPORT Tensor stack(const std::vector<Tensor>& parts, int64_t axis);
EFFLOW_EXPORT Tensor expand(const Tensor& a, const Shape& shape);  // broadcast to shape
// Picks entries `indices` along `axis` (repeats allowed; gradients accumulate).
EFFLOW_EXPORT Tensor index_select(const Tensor& a, int64_t axis,
                                  const std::vector<int64_t>& indices);
// out[i0..,j,..] = a[i0.., index[i0..,j,..], ..] along `axis`; index has `index_shape`, which
// matches a's shape except along `axis`.
EFFLOW_EXPORT Tensor gather(const Tensor& a, int64_t axis, const std::vector<int64_t>& index,
                            const Shape& index_shape);

// ---------------------------------------------------------------- convolution and pooling
struct Conv1dOptions {
  int64_t stride = 1;
  int64_t padding = 0;
  int64_t dilation = 1;
  int64_t groups = 1;
  // kBatchInnermost: x [Cin, T, B] -> [Cout, T', B]. It needs groups 1 and padding at most
  // dilation * (K - 1), which the direct kernels take (every convolution of the UNet).
  SequenceLayout layout = SequenceLayout::kBatchFirst;
};
// x [B, Cin, T], weight [Cout, Cin/groups, K], bias [Cout] or undefined -> [B, Cout, T'].
EFFLOW_EXPORT Tensor conv1d(const Tensor& x, const Tensor& weight, const Tensor& bias,
                            const Conv1dOptions& options = {});

struct ConvTranspose1dOptions {
  int64_t stride = 1;
  int64_t padding = 0;
  int64_t output_padding = 0;
  int64_t dilation = 1;
  int64_t groups = 1;
  SequenceLayout layout = SequenceLayout::kBatchFirst;  // as Conv1dOptions's
};
// x [B, Cin, T], weight [Cin, Cout/groups, K] (PyTorch layout) -> [B, Cout, T'] with
// T' = (T-1)*stride - 2*padding + dilation*(K-1) + output_padding + 1.
EFFLOW_EXPORT Tensor conv_transpose1d(const Tensor& x, const Tensor& weight, const Tensor& bias,
                                      const ConvTranspose1dOptions& options = {});

struct Conv2dOptions {
  std::array<int64_t, 2> stride = {1, 1};
  std::array<int64_t, 2> padding = {0, 0};
  int64_t groups = 1;
};
// x [B, Cin, H, W], weight [Cout, Cin/groups, KH, KW] -> [B, Cout, H', W'].
EFFLOW_EXPORT Tensor conv2d(const Tensor& x, const Tensor& weight, const Tensor& bias,
                            const Conv2dOptions& options = {});

struct Pool2dOptions {
  std::array<int64_t, 2> kernel = {2, 2};
  std::array<int64_t, 2> stride = {2, 2};
  std::array<int64_t, 2> padding = {0, 0};
};
EFFLOW_EXPORT Tensor max_pool2d(const Tensor& x, const Pool2dOptions& options);
// Padding counts as zeros in the average (PyTorch's count_include_pad=True).
EFFLOW_EXPORT Tensor avg_pool2d(const Tensor& x, const Pool2dOptions& options);
// PyTorch's adaptive average pooling bins: [floor(i*H/oh), ceil((i+1)*H/oh)).
EFFLOW_EXPORT Tensor adaptive_avg_pool2d(const Tensor& x, int64_t out_h, int64_t out_w);

// ---------------------------------------------------------------- normalisation and losses
// x [B, C, ...] (kBatchInnermost: [C, T, B]); weight and bias [C] (either may be undefined).
EFFLOW_EXPORT Tensor group_norm(const Tensor& x, int64_t groups, const Tensor& weight,
                                const Tensor& bias, double eps = 1e-5,
                                SequenceLayout layout = SequenceLayout::kBatchFirst);
// Normalises over the last `normalized_dims` dimensions; weight and bias have their shape.
EFFLOW_EXPORT Tensor layer_norm(const Tensor& x, int64_t normalized_dims, const Tensor& weight,
                                const Tensor& bias, double eps = 1e-5);
EFFLOW_EXPORT Tensor mse_loss(const Tensor& prediction, const Tensor& target);  // mean

// ---------------------------------------------------------------- embeddings
// t [B] -> [B, dim]: (sin(t f_i), cos(t f_i)) with f_i = exp(-log(10000) i / (dim/2 - 1)),
// as Diffusion Policy's SinusoidalPosEmb. dim must be even and >= 4.
EFFLOW_EXPORT Tensor sinusoidal_embedding(const Tensor& t, int64_t dim);

}  // namespace efflow
