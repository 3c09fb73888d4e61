// Convolutions: conv1d, conv2d and conv_transpose1d.
//
// Two paths share the geometry below:
// - The direct path (1-D, one group, padding within the kernel's reach: every convolution of the
//   UNet) runs the register-blocked kernels of direct_conv.h on the batch-innermost ("TB")
//   layout, where a kernel tap reads one contiguous run of T * B values. Inputs given as
//   [B, C, T] are transposed into it and the results back; inputs already batch innermost
//   (SequenceLayout::kBatchInnermost, the UNet's activations) are only padded.
// - Everything else (2-D, grouped) unfolds a chunk of the batch into col [Cin*KH*KW, Ho*Wo*nb]
//   with the batch innermost, so each group costs ONE Eigen GEMM over the whole chunk, and
//   transposes the result back to [nb, Cout, Ho, Wo].
//
// conv_transpose1d is the adjoint of conv1d with the same weight: its forward is conv1d's input
// gradient, its input gradient is conv1d's forward, and both share the weight gradient kernel.
#include <malloc.h>

#include <Eigen/Core>
#include <algorithm>
#include <cstring>
#include <type_traits>

#include "efflow/tensor/direct_conv.h"
#include "efflow/tensor/ops.h"
#include "efflow/tensor/parallel_gemm.h"
#include "efflow/tensor/tensor_impl.h"
#include "efflow/tensor/threads.h"
#include "efflow/tensor/transpose_tiles.h"

namespace efflow {
namespace {

// Work (elements) below which a loop is not worth splitting across threads.
constexpr int64_t kConvGrain = 1 << 14;
// Largest col buffer (elements) one chunk of the batch may unfold into; larger batches are
// processed in chunks so that images do not need gigabytes of scratch.
constexpr int64_t kMaxColElements = int64_t{1} << 22;

// Eigen's GEMM allocates its packing buffers (hundreds of KiB) on every call. With glibc's
// default thresholds each of those is an mmap/munmap or a heap trim, i.e. fresh zeroed pages
// and page faults on every GEMM: that cost the UNet's convolutions up to 3x. Keep freed memory
// in the heap instead (process-wide; set once when the library loads).
[[maybe_unused]] const bool kMallocTuned = [] {
  mallopt(M_MMAP_THRESHOLD, 256 << 20);
  mallopt(M_TRIM_THRESHOLD, 1 << 30);
  return true;
}();

template <class T>
using RowMatrix = Eigen::Matrix<T, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;
template <class T>
using ConstMatrixMap = Eigen::Map<const RowMatrix<T>>;
template <class T>
using MatrixMap = Eigen::Map<RowMatrix<T>>;

// C (+)= op(A) op(B) for row-major blocks; A is [a_rows, a_cols] before op.
template <class T>
void gemm(const T* a, int64_t a_rows, int64_t a_cols, bool transpose_a, const T* b, int64_t b_rows,
          int64_t b_cols, bool transpose_b, T* c, bool accumulate) {
  ConstMatrixMap<T> A(a, a_rows, a_cols);
  ConstMatrixMap<T> B(b, b_rows, b_cols);
  MatrixMap<T> C(c, transpose_a ? a_cols : a_rows, transpose_b ? b_rows : b_cols);
  if (!transpose_a && !transpose_b) detail::parallel_product(C, A, B, accumulate);
  if (!transpose_a && transpose_b) detail::parallel_product(C, A, B.transpose(), accumulate);
  if (transpose_a && !transpose_b) detail::parallel_product(C, A.transpose(), B, accumulate);
  if (transpose_a && transpose_b) {
    detail::parallel_product(C, A.transpose(), B.transpose(), accumulate);
  }
}

// Geometry of a 2-D convolution "input [B, Cin, H, W] -> output [B, Cout, Ho, Wo]" with a
// weight [Cout, Cin/groups, KH, KW]. For conv_transpose1d the roles are swapped: its output is
// this geometry's input.
struct ConvGeometry {
  int64_t batch = 0, in_channels = 0, in_h = 1, in_w = 0;
  int64_t out_channels = 0, kernel_h = 1, kernel_w = 1;
  int64_t stride_h = 1, stride_w = 1, pad_h = 0, pad_w = 0, dil_h = 1, dil_w = 1;
  int64_t groups = 1;
  int64_t out_h = 1, out_w = 0;
  // Input and output held batch innermost ([C, W, B], SequenceLayout::kBatchInnermost) rather
  // than [B, C, W]. 1-D and the direct path only.
  bool batch_innermost = false;

  int64_t in_plane() const { return in_h * in_w; }
  int64_t out_plane() const { return out_h * out_w; }
  int64_t in_per_group() const { return in_channels / groups; }
  int64_t out_per_group() const { return out_channels / groups; }
  int64_t kernel_area() const { return kernel_h * kernel_w; }
  int64_t col_rows() const { return in_channels * kernel_area(); }
  int64_t col_rows_per_group() const { return in_per_group() * kernel_area(); }
  // Samples per chunk.
  int64_t chunk() const {
    const int64_t per_sample = std::max<int64_t>(1, col_rows() * out_plane());
    return std::clamp<int64_t>(kMaxColElements / per_sample, 1, std::max<int64_t>(batch, 1));
  }
};

int64_t conv_out_size(int64_t in, int64_t kernel, int64_t stride, int64_t pad, int64_t dil,
                      const char* op) {
  const int64_t span = in + 2 * pad - dil * (kernel - 1) - 1;
  EFFLOW_CHECK(span >= 0) << op << ": input size " << in << " (padding " << pad
                          << ") is smaller than the dilated kernel " << dil * (kernel - 1) + 1;
  return span / stride + 1;
}

// tb[j * tb_stride + k] = samples[k * sample_stride + j] for j < run, k < count: the runs of
// `count` samples into the batch-innermost layout.
template <class T>
void samples_to_tb(const T* samples, int64_t sample_stride, int64_t run, int64_t tb_stride,
                   int64_t count, T* tb) {
  detail::transpose_add(samples, sample_stride, count, run, T(0), tb, tb_stride);
}

// The reverse, adding `add`: samples[k * sample_stride + j] = tb[j * nb + k] + add.
template <class T>
void tb_to_samples(const T* tb, int64_t run, int64_t nb, int64_t count, T add, T* samples,
                   int64_t sample_stride) {
  detail::transpose_add(tb, nb, run, count, add, samples, sample_stride);
}

// Layout of a chunk inside the kernels: the batch is the innermost dimension ("TB" layout),
// i.e. a [nb, C, H, W] slice is held as [C, H, W, nb]. A kernel tap then reads whole runs of
// Wo*nb contiguous values (nb for strided convolutions), so im2col and col2im are long memcpys
// and vector adds even for the UNet's T = 4 rows.

// xp[ci][h + ph][w + pw][b] = x[b0 + b][ci][h][w]; the padding is zero. xp is
// [Cin, H + 2ph, W + 2pw, nb].
template <class T>
void to_padded_tb(const ConvGeometry& g, const T* x, int64_t b0, int64_t nb, T* xp) {
  const int64_t hp = g.in_h + 2 * g.pad_h, wp = g.in_w + 2 * g.pad_w;
  const int64_t padded_plane = hp * wp * nb;
  parallel_for(g.in_channels, std::max<int64_t>(1, kConvGrain / std::max<int64_t>(1, padded_plane)),
               [&](int64_t c0, int64_t c1) {
                 for (int64_t ci = c0; ci < c1; ++ci) {
                   T* dst = xp + ci * padded_plane;
                   // Only the padding is zeroed; the rest is written below.
                   std::fill(dst, dst + g.pad_h * wp * nb, T(0));
                   std::fill(dst + (g.pad_h + g.in_h) * wp * nb, dst + padded_plane, T(0));
                   for (int64_t h = 0; h < g.in_h; ++h) {
                     T* row = dst + (h + g.pad_h) * wp * nb;
                     std::fill(row, row + g.pad_w * nb, T(0));
                     std::fill(row + (g.pad_w + g.in_w) * nb, row + wp * nb, T(0));
                   }
                   const T* first = x + (b0 * g.in_channels + ci) * g.in_plane();
                   const int64_t sample_stride = g.in_channels * g.in_plane();
                   for (int64_t h = 0; h < g.in_h; ++h) {
                     samples_to_tb(first + h * g.in_w, sample_stride, g.in_w, nb, nb,
                                   dst + ((h + g.pad_h) * wp + g.pad_w) * nb);
                   }
                 }
               });
}

// The adjoint: dx[b0 + b][ci][h][w] = dxp[ci][h + ph][w + pw][b] (the padding is dropped).
template <class T>
void from_padded_tb(const ConvGeometry& g, const T* dxp, int64_t b0, int64_t nb, T* dx) {
  const int64_t hp = g.in_h + 2 * g.pad_h, wp = g.in_w + 2 * g.pad_w;
  const int64_t padded_plane = hp * wp * nb;
  parallel_for(g.in_channels, std::max<int64_t>(1, kConvGrain / std::max<int64_t>(1, padded_plane)),
               [&](int64_t c0, int64_t c1) {
                 for (int64_t ci = c0; ci < c1; ++ci) {
                   const T* src = dxp + ci * padded_plane;
                   T* first = dx + (b0 * g.in_channels + ci) * g.in_plane();
                   const int64_t sample_stride = g.in_channels * g.in_plane();
                   for (int64_t h = 0; h < g.in_h; ++h) {
                     tb_to_samples(src + ((h + g.pad_h) * wp + g.pad_w) * nb, g.in_w, nb, nb, T(0),
                                   first + h * g.in_w, sample_stride);
                   }
                 }
               });
}

// col[r][(oh*Wo + ow)*nb + b] = xp[ci][oh*sh + kh*dh][ow*sw + kw*dw][b] with
// r = (ci*KH + kh)*KW + kw; col is [Cin*KH*KW, Ho*Wo*nb].
template <class T>
void im2col(const ConvGeometry& g, const T* xp, int64_t nb, T* col) {
  const int64_t hp = g.in_h + 2 * g.pad_h, wp = g.in_w + 2 * g.pad_w;
  const int64_t n = g.out_plane() * nb, run = g.out_w * nb;
  parallel_for(g.col_rows(), std::max<int64_t>(1, kConvGrain / std::max<int64_t>(1, n)),
               [&](int64_t r0, int64_t r1) {
                 for (int64_t r = r0; r < r1; ++r) {
                   const int64_t kw = r % g.kernel_w;
                   const int64_t kh = (r / g.kernel_w) % g.kernel_h;
                   const int64_t ci = r / g.kernel_area();
                   for (int64_t oh = 0; oh < g.out_h; ++oh) {
                     const T* src =
                         xp + ((ci * hp + oh * g.stride_h + kh * g.dil_h) * wp + kw * g.dil_w) * nb;
                     T* dst = col + r * n + oh * run;
                     if (g.stride_w == 1) {
                       std::memcpy(dst, src, run * sizeof(T));
                     } else {
                       for (int64_t ow = 0; ow < g.out_w; ++ow) {
                         std::memcpy(dst + ow * nb, src + ow * g.stride_w * nb, nb * sizeof(T));
                       }
                     }
                   }
                 }
               });
}

// The adjoint of im2col: dxp[ci][...] += col[r][...]; dxp must start at zero. Channels run in
// parallel (each owns its plane of dxp, so there are no races).
template <class T>
void col2im(const ConvGeometry& g, const T* col, int64_t nb, T* dxp) {
  const int64_t hp = g.in_h + 2 * g.pad_h, wp = g.in_w + 2 * g.pad_w;
  const int64_t n = g.out_plane() * nb, run = g.out_w * nb;
  parallel_for(
      g.in_channels, std::max<int64_t>(1, kConvGrain / std::max<int64_t>(1, n * g.kernel_area())),
      [&](int64_t c0, int64_t c1) {
        for (int64_t ci = c0; ci < c1; ++ci) {
          for (int64_t kh = 0; kh < g.kernel_h; ++kh) {
            for (int64_t kw = 0; kw < g.kernel_w; ++kw) {
              const int64_t r = (ci * g.kernel_h + kh) * g.kernel_w + kw;
              for (int64_t oh = 0; oh < g.out_h; ++oh) {
                T* dst =
                    dxp + ((ci * hp + oh * g.stride_h + kh * g.dil_h) * wp + kw * g.dil_w) * nb;
                const T* src = col + r * n + oh * run;
                if (g.stride_w == 1) {
                  for (int64_t j = 0; j < run; ++j) dst[j] += src[j];
                } else {
                  for (int64_t ow = 0; ow < g.out_w; ++ow) {
                    T* d = dst + ow * g.stride_w * nb;
                    const T* sp = src + ow * nb;
                    for (int64_t b = 0; b < nb; ++b) d[b] += sp[b];
                  }
                }
              }
            }
          }
        }
      });
}

// [B, C, plane] samples b0..b0+nb -> [C, plane*nb] in TB layout (the GEMM layout).
template <class T>
void to_tb(const T* in, int64_t b0, int64_t nb, int64_t channels, int64_t plane, T* out) {
  parallel_for(channels, std::max<int64_t>(1, kConvGrain / std::max<int64_t>(1, plane * nb)),
               [&](int64_t c0, int64_t c1) {
                 const int64_t sample_stride = channels * plane;
                 for (int64_t c = c0; c < c1; ++c) {
                   T* dst = out + c * plane * nb;
                   const T* first = in + (b0 * channels + c) * plane;
                   samples_to_tb(first, sample_stride, plane, nb, nb, dst);
                 }
               });
}

// [C, plane*nb] in TB layout -> [B, C, plane] samples b0..b0+nb, adding bias[c] when given.
template <class T>
void from_tb(const T* in, int64_t b0, int64_t nb, int64_t channels, int64_t plane, const T* bias,
             T* out) {
  parallel_for(channels, std::max<int64_t>(1, kConvGrain / std::max<int64_t>(1, plane * nb)),
               [&](int64_t c0, int64_t c1) {
                 const int64_t sample_stride = channels * plane;
                 for (int64_t c = c0; c < c1; ++c) {
                   const T* src = in + c * plane * nb;
                   const T v = bias ? bias[c] : T(0);
                   T* first = out + (b0 * channels + c) * plane;
                   tb_to_samples(src, plane, nb, nb, v, first, sample_stride);
                 }
               });
}

// out[b, c, :] += bias[c] for the whole batch.
template <class T>
void add_channel_bias(const T* bias, int64_t batch, int64_t channels, int64_t plane, T* out) {
  parallel_for(batch * channels, std::max<int64_t>(1, kConvGrain / std::max<int64_t>(1, plane)),
               [&](int64_t i0, int64_t i1) {
                 for (int64_t i = i0; i < i1; ++i) {
                   const T v = bias[i % channels];
                   T* d = out + i * plane;
                   for (int64_t j = 0; j < plane; ++j) d[j] += v;
                 }
               });
}

// Runs body(group) for every group: groups in parallel (serial GEMMs) when there are enough of
// them to occupy the threads, otherwise one after another with threaded GEMMs.
template <class F>
void for_each_group(int64_t groups, F&& body) {
  if (groups > 1 && num_threads() > 1) {
    parallel_for(groups, 1, [&](int64_t g0, int64_t g1) {
      for (int64_t grp = g0; grp < g1; ++grp) body(grp);
    });
  } else {
    for (int64_t grp = 0; grp < groups; ++grp) body(grp);
  }
}

// ---------------------------------------------------------------- the direct path
// 1-D convolutions of one group, the UNet's, run on the kernels of direct_conv.h: they read the
// padded TB layout of the whole batch directly, with no im2col matrix and no GEMM packing. A
// strided one reads one run of the batch per output position. The data gradient is a stride-1
// correlation too: of the output gradient placed at every stride-th position (zeros between,
// as a transposed convolution spreads it) and padded by dilation * (K - 1) - padding, with the
// weight transposed and its taps reversed. That needs the padding to be at most the kernel's
// reach. Everything else (2-D, grouped) takes im2col below.
int64_t direct_reach(const ConvGeometry& g) { return g.dil_w * (g.kernel_w - 1); }

// Where output position t of the gradient sits in the data gradient's input: at
// direct_grad_left + stride * t of rows of direct_grad_positions positions.
int64_t direct_grad_left(const ConvGeometry& g) { return direct_reach(g) - g.pad_w; }
int64_t direct_grad_positions(const ConvGeometry& g) { return g.in_w + direct_reach(g); }

bool runs_direct(const ConvGeometry& g) {
  return g.in_h == 1 && g.kernel_h == 1 && g.out_h == 1 && g.pad_h == 0 && g.stride_h == 1 &&
         g.groups == 1 && g.pad_w <= direct_reach(g) &&
         direct_grad_left(g) + g.stride_w * (g.out_w - 1) < direct_grad_positions(g);
}

// The columns of the convolution's output over its padded input's: one run for stride 1, one
// per output position otherwise.
detail::ColumnRuns direct_columns(const ConvGeometry& g) {
  const int64_t nb = g.batch;
  if (g.stride_w == 1) return detail::ColumnRuns::single(g.out_w * nb);
  return {g.out_w, nb, g.stride_w * nb, nb};
}

// A buffer of `size` elements with the kernels' read slack after it, zeroed.
template <class T>
Tensor with_slack(int64_t size) {
  constexpr int64_t slack = detail::correlate_slack<T>();
  Tensor t = Tensor::empty({size + slack}, dtype_of<T>());
  std::fill(t.data<T>() + size, t.data<T>() + size + slack, T(0));
  return t;
}

// The whole batch of x in padded TB layout, [Cin, (W + 2 pad) * B] (plus slack). Batch
// innermost, x is that layout already: its rows are copied whole between zeroed padding.
template <class T>
Tensor direct_padded_input(const ConvGeometry& g, const T* x) {
  const int64_t nb = g.batch, run = g.in_w * nb, pad = g.pad_w * nb, row = run + 2 * pad;
  Tensor xp = with_slack<T>(g.in_channels * row);
  T* d = xp.data<T>();
  if (!g.batch_innermost) {
    to_padded_tb(g, x, 0, nb, d);
    return xp;
  }
  parallel_for(g.in_channels, std::max<int64_t>(1, kConvGrain / std::max<int64_t>(1, row)),
               [&](int64_t c0, int64_t c1) {
                 for (int64_t c = c0; c < c1; ++c) {
                   T* dst = d + c * row;
                   std::fill(dst, dst + pad, T(0));
                   std::memcpy(dst + pad, x + c * run, run * sizeof(T));
                   std::fill(dst + pad + run, dst + row, T(0));
                 }
               });
  return xp;
}

// The output gradient [B, Cout, Wo] (batch innermost: [Cout, Wo, B]) laid out for the data
// gradient: [Cout, direct_grad_positions * B] (plus slack) in TB layout.
template <class T>
Tensor direct_padded_output_grad(const ConvGeometry& g, const T* gout) {
  const int64_t nb = g.batch, left = direct_grad_left(g), stride = g.stride_w;
  const int64_t row = direct_grad_positions(g) * nb;
  const int64_t first = left * nb, last = (left + stride * (g.out_w - 1) + 1) * nb;
  Tensor gp = with_slack<T>(g.out_channels * row);
  T* d = gp.data<T>();
  const int64_t sample_stride = g.out_channels * g.out_w;
  parallel_for(g.out_channels, std::max<int64_t>(1, kConvGrain / std::max<int64_t>(1, row)),
               [&](int64_t c0, int64_t c1) {
                 for (int64_t c = c0; c < c1; ++c) {
                   T* dst = d + c * row;
                   if (stride == 1) {  // every position between first and last is written
                     std::fill(dst, dst + first, T(0));
                     std::fill(dst + last, dst + row, T(0));
                   } else {
                     std::fill(dst, dst + row, T(0));
                   }
                   if (!g.batch_innermost) {
                     samples_to_tb(gout + c * g.out_w, sample_stride, g.out_w, stride * nb, nb,
                                   dst + first);
                   } else if (stride == 1) {
                     std::memcpy(dst + first, gout + c * g.out_w * nb, g.out_w * nb * sizeof(T));
                   } else {
                     for (int64_t t = 0; t < g.out_w; ++t) {
                       std::memcpy(dst + first + t * stride * nb, gout + (c * g.out_w + t) * nb,
                                   nb * sizeof(T));
                     }
                   }
                 }
               });
  return gp;
}

// The weight [Cout, Cin, K] as correlate_taps reads it: by output channel, or (`adjoint`, for the
// data gradient) by input channel with the taps reversed.
template <class T>
detail::TapWeights<T> direct_weights(const ConvGeometry& g, const T* w, bool adjoint) {
  const int64_t cin = g.in_channels, taps = g.kernel_w;
  if (adjoint) return {w + taps - 1, taps, cin * taps, -1};
  return {w, cin * taps, taps, 1};
}

// correlate_taps over the taps of g's kernel into `out`, bias added. Batch innermost ([rows,
// width, B]) or for one sample (whose TB layout is already the samples') it writes `out` in
// place; samples [B, rows, width] go through a TB buffer and a transpose.
// x's rows hold zeros outside [nonzero_begin, nonzero_end) (the padding).
template <class T>
void correlate_into_output(const ConvGeometry& g, const T* x, int64_t x_row, int64_t channels,
                           const detail::TapWeights<T>& w, int64_t rows, const T* bias,
                           const detail::ColumnRuns& columns, int64_t width, int64_t nonzero_begin,
                           int64_t nonzero_end, T* out) {
  const int64_t nb = g.batch, count = width * nb;
  const bool in_place = g.batch_innermost || nb == 1;
  Tensor buffer;
  T* y = out;
  if (!in_place) {
    buffer = Tensor::empty({rows * count}, dtype_of<T>());
    y = buffer.data<T>();
  }
  detail::correlate_taps<T>(x, x_row, channels, g.kernel_w, g.dil_w * nb, w, rows,
                            in_place ? bias : nullptr, columns, y, count, nonzero_begin,
                            nonzero_end);
  if (!in_place) from_tb<T>(y, 0, nb, rows, width, bias, out);
}

// out = conv(x) + bias from the padded input xp (direct_padded_input).
template <class T>
void direct_forward(const ConvGeometry& g, const T* xp, const T* w, const T* bias, T* out) {
  const int64_t nb = g.batch;
  correlate_into_output(g, xp, (g.in_w + 2 * g.pad_w) * nb, g.in_channels,
                        direct_weights(g, w, false), g.out_channels, bias, direct_columns(g),
                        g.out_w, g.pad_w * nb, (g.pad_w + g.in_w) * nb, out);
}

// dx from the padded output gradient gp (direct_padded_output_grad).
template <class T>
void direct_data_grad(const ConvGeometry& g, const T* gp, const T* w, T* dx) {
  const int64_t nb = g.batch, left = direct_grad_left(g);
  correlate_into_output(g, gp, direct_grad_positions(g) * nb, g.out_channels,
                        direct_weights(g, w, true), g.in_channels, static_cast<const T*>(nullptr),
                        detail::ColumnRuns::single(g.in_w * nb), g.in_w, left * nb,
                        (left + g.stride_w * (g.out_w - 1) + 1) * nb, dx);
}

// dw = G xp^T per tap, G the output gradient in TB layout with rows `g_row` apart and output
// position t at column t * g_step: the batch for a plain TB layout, stride x batch inside
// direct_padded_output_grad's (the same for stride 1).
template <class T>
void direct_weight_grad(const ConvGeometry& g, const T* xp, const T* gm, int64_t g_row,
                        int64_t g_step, T* dw) {
  const int64_t nb = g.batch;
  detail::ColumnRuns columns = direct_columns(g);
  if (g.stride_w != 1) columns.output_step = g_step;
  detail::correlate_taps_weight_grad(gm, g_row, g.out_channels, xp, (g.in_w + 2 * g.pad_w) * nb,
                                     g.in_channels, g.kernel_w, g.dil_w * nb, columns, dw, false);
}

// The direct path's share of conv_col_products (its arguments, and `saved_col` is a padded input).
template <class T>
void direct_col_products(const ConvGeometry& g, const T* input, const T* saved_xp, const T* w,
                         const T* bias, T* out, const T* gout, T* dw, Tensor* keep_xp,
                         bool gout_is_tb) {
  Tensor xp_buffer;
  const T* xp = saved_xp;
  if (!xp) {
    xp_buffer = direct_padded_input(g, input);
    xp = xp_buffer.data<T>();
  }
  if (out) direct_forward(g, xp, w, bias, out);
  if (dw) {
    const int64_t columns = g.out_w * g.batch;
    Tensor g_buffer;
    const T* gm = gout;
    if (g.batch > 1 && !gout_is_tb && !g.batch_innermost) {
      g_buffer = Tensor::empty({g.out_channels * columns}, dtype_of<T>());
      to_tb(gout, 0, g.batch, g.out_channels, g.out_w, g_buffer.data<T>());
      gm = g_buffer.data<T>();
    }
    direct_weight_grad(g, xp, gm, columns, g.batch, dw);
  }
  if (keep_xp && !saved_xp) *keep_xp = xp_buffer;
}

// The backward of a direct-path convolution: the output gradient is laid out once, padded, and
// both products and the bias gradient read it (the weight gradient and the bias its interior).
// `xp` is the padded input the forward kept, or undefined.
template <class T>
void direct_backward(const ConvGeometry& g, const Tensor& x, const Tensor& weight,
                     const Tensor& bias, const Tensor& xp, const Tensor& gout, Tensor& gx,
                     Tensor& gw, Tensor& gb) {
  const Tensor gp = direct_padded_output_grad(g, gout.data<T>());
  const int64_t row = direct_grad_positions(g) * g.batch, step = g.stride_w * g.batch;
  const T* interior = gp.data<T>() + direct_grad_left(g) * g.batch;
  if (x.requires_grad()) {
    gx = Tensor::empty(x.shape(), x.dtype());
    direct_data_grad(g, gp.data<T>(), weight.data<T>(), gx.data<T>());
  }
  if (weight.requires_grad()) {
    gw = Tensor::empty(weight.shape(), weight.dtype());
    const Tensor input = xp.defined() ? xp : direct_padded_input(g, x.data<T>());
    direct_weight_grad(g, input.data<T>(), interior, row, step, gw.data<T>());
  }
  if (bias.defined() && bias.requires_grad()) {
    gb = Tensor::empty(bias.shape(), bias.dtype());
    // Between a strided convolution's positions the layout holds zeros: they add nothing.
    const int64_t span = (g.stride_w * (g.out_w - 1) + 1) * g.batch;
    using Rows = Eigen::Map<const RowMatrix<T>, 0, Eigen::OuterStride<>>;
    Eigen::Map<Eigen::Matrix<T, Eigen::Dynamic, 1>>(gb.data<T>(), g.out_channels) =
        Rows(interior, g.out_channels, span, Eigen::OuterStride<>(row)).rowwise().sum();
  }
}

// With col = im2col(input) per chunk (or `saved_col` when the whole batch was unfolded before):
//   out = W col            when out is given ([B, Cout, Ho, Wo], bias added when given)
//   dw (+)= G col^T        when dw is given, G = gout in channel-major layout
// `keep_col` receives the unfolded batch when it fits one chunk (for a later weight gradient).
template <class T>
void conv_col_products(const ConvGeometry& g, const T* input, const T* saved_col, const T* w,
                       const T* bias, T* out, const T* gout, T* dw, Tensor* keep_col,
                       bool gout_is_tb = false) {
  if (runs_direct(g)) {
    direct_col_products(g, input, saved_col, w, bias, out, gout, dw, keep_col, gout_is_tb);
    return;
  }
  const int64_t chunk = g.chunk(), plane = g.out_plane();
  const int64_t rows_g = g.col_rows_per_group(), cout_g = g.out_per_group();
  const int64_t padded_plane = (g.in_h + 2 * g.pad_h) * (g.in_w + 2 * g.pad_w);
  const DType dtype = dtype_of<T>();
  Tensor col_buffer, x_buffer, y_buffer, g_buffer;
  for (int64_t b0 = 0; b0 < g.batch; b0 += chunk) {
    const int64_t nb = std::min(chunk, g.batch - b0), n = nb * plane;
    const T* col = saved_col;
    if (!col) {
      if (!col_buffer.defined()) {
        col_buffer = Tensor::empty({g.col_rows() * n}, dtype);
        x_buffer = Tensor::empty({g.in_channels * padded_plane * nb}, dtype);
      }
      to_padded_tb(g, input, b0, nb, x_buffer.data<T>());
      im2col(g, x_buffer.data<T>(), nb, col_buffer.data<T>());
      col = col_buffer.data<T>();
    }
    if (out) {
      // A single sample's [Cout, plane] result is already in the output layout.
      T* y = out + b0 * g.out_channels * plane;
      if (nb > 1) {
        if (!y_buffer.defined()) y_buffer = Tensor::empty({g.out_channels * n}, dtype);
        y = y_buffer.data<T>();
      }
      for_each_group(g.groups, [&](int64_t grp) {
        gemm(w + grp * cout_g * rows_g, cout_g, rows_g, false, col + grp * rows_g * n, rows_g, n,
             false, y + grp * cout_g * n, false);
      });
      if (nb > 1) {
        from_tb(y, b0, nb, g.out_channels, plane, bias, out);
      } else if (bias) {
        add_channel_bias(bias, 1, g.out_channels, plane, y);
      }
    }
    if (dw) {
      const T* gm = gout + b0 * g.out_channels * plane;
      if (nb > 1 && !gout_is_tb) {
        if (!g_buffer.defined()) g_buffer = Tensor::empty({g.out_channels * n}, dtype);
        to_tb(gout, b0, nb, g.out_channels, plane, g_buffer.data<T>());
        gm = g_buffer.data<T>();
      }
      const bool accumulate = b0 > 0;
      for_each_group(g.groups, [&](int64_t grp) {
        gemm(gm + grp * cout_g * n, cout_g, n, false, col + grp * rows_g * n, rows_g, n, true,
             dw + grp * cout_g * rows_g, accumulate);
      });
    }
    if (keep_col && chunk >= g.batch && !saved_col) *keep_col = col_buffer;
  }
}

// dx = col2im(W^T G) with G = gout in TB layout (dx is fully written).
template <class T>
void conv_data_grad(const ConvGeometry& g, const T* gout, const T* w, T* dx,
                    bool gout_is_tb = false) {
  if (runs_direct(g)) {
    // Only the im2col path's backward shares a TB-layout gradient; direct_backward lays its own.
    EFFLOW_CHECK(!gout_is_tb) << "conv_data_grad: the direct path takes the gradient as samples";
    const Tensor gp = direct_padded_output_grad(g, gout);
    direct_data_grad(g, gp.data<T>(), w, dx);
    return;
  }
  const int64_t chunk = g.chunk(), plane = g.out_plane();
  const int64_t rows_g = g.col_rows_per_group(), cout_g = g.out_per_group();
  const int64_t padded_plane = (g.in_h + 2 * g.pad_h) * (g.in_w + 2 * g.pad_w);
  const DType dtype = dtype_of<T>();
  Tensor col_buffer, g_buffer, dx_buffer;
  for (int64_t b0 = 0; b0 < g.batch; b0 += chunk) {
    const int64_t nb = std::min(chunk, g.batch - b0), n = nb * plane;
    const T* gm = gout + b0 * g.out_channels * plane;
    if (nb > 1 && !gout_is_tb) {
      if (!g_buffer.defined()) g_buffer = Tensor::empty({g.out_channels * n}, dtype);
      to_tb(gout, b0, nb, g.out_channels, plane, g_buffer.data<T>());
      gm = g_buffer.data<T>();
    }
    if (!col_buffer.defined()) {
      col_buffer = Tensor::empty({g.col_rows() * n}, dtype);
      dx_buffer = Tensor::empty({g.in_channels * padded_plane * nb}, dtype);
    }
    T* col = col_buffer.data<T>();
    for_each_group(g.groups, [&](int64_t grp) {
      gemm(w + grp * cout_g * rows_g, cout_g, rows_g, true, gm + grp * cout_g * n, cout_g, n, false,
           col + grp * rows_g * n, false);
    });
    T* dxp = dx_buffer.data<T>();
    std::fill(dxp, dxp + g.in_channels * padded_plane * nb, T(0));
    col2im(g, col, nb, dxp);
    from_padded_tb(g, dxp, b0, nb, dx);
  }
}

// Sums a [B, C, plane] gradient over batch and plane.
template <class T>
void bias_grad(const T* gout, int64_t batch, int64_t channels, int64_t plane, T* db) {
  for (int64_t c = 0; c < channels; ++c) db[c] = T(0);
  for (int64_t b = 0; b < batch; ++b) {
    for (int64_t c = 0; c < channels; ++c) {
      const T* s = gout + (b * channels + c) * plane;
      T acc = 0;
      for (int64_t j = 0; j < plane; ++j) acc += s[j];
      db[c] += acc;
    }
  }
}

void check_conv_inputs(const Tensor& x, const Tensor& weight, const Tensor& bias, int64_t dims,
                       int64_t groups, int64_t bias_size, const char* op) {
  check_same_dtype(x, weight, op);
  EFFLOW_CHECK(x.dim() == dims + 2 && weight.dim() == dims + 2)
      << op << ": expects input and weight with " << dims + 2 << " dimensions, got "
      << shape_string(x.shape()) << " and " << shape_string(weight.shape());
  EFFLOW_CHECK(groups >= 1) << op << ": groups must be positive, got " << groups;
  if (bias.defined()) {
    check_same_dtype(x, bias, op);
    EFFLOW_CHECK(bias.dim() == 1 && bias.size(0) == bias_size)
        << op << ": bias " << shape_string(bias.shape()) << ", expected [" << bias_size << "]";
  }
}

// The batch-innermost layout exists for the direct kernels only.
void check_batch_innermost(const ConvGeometry& g, const char* op) {
  EFFLOW_CHECK(!g.batch_innermost || runs_direct(g))
      << op << ": the batch-innermost layout needs groups 1 and padding <= dilation * (K - 1), "
      << "got groups " << g.groups << ", padding " << g.pad_w << ", K " << g.kernel_w;
}

// A convolution (conv1d / conv2d) in the given geometry; x and weight are already checked.
Tensor convolution(const Tensor& x, const Tensor& weight, const Tensor& bias, const ConvGeometry& g,
                   const Shape& out_shape, const char* op) {
  num_threads();  // makes sure the thread setting is initialised (EFFLOW_NUM_THREADS read)
  Tensor out = Tensor::empty(out_shape, x.dtype());
  const bool grad = needs_grad(x, weight, bias);
  Tensor col;
  dispatch_dtype(x.dtype(), [&]<class T>() {
    conv_col_products<T>(g, x.data<T>(), nullptr, weight.data<T>(),
                         bias.defined() ? bias.data<T>() : nullptr, out.data<T>(), nullptr, nullptr,
                         grad && weight.requires_grad() ? &col : nullptr);
  });
  if (grad) {
    record(
        out, {x, weight, bias},
        [x, weight, bias, g, col](const Tensor& gout) {
          Tensor gx, gw, gb;
          dispatch_dtype(gout.dtype(), [&]<class T>() {
            if (runs_direct(g)) {
              direct_backward<T>(g, x, weight, bias, col, gout, gx, gw, gb);
              return;
            }
            // Both products read gout in TB layout: transpose it once when the batch is one
            // chunk.
            const T* gm = gout.data<T>();
            Tensor g_tb;
            const bool share =
                x.requires_grad() && weight.requires_grad() && g.batch > 1 && g.chunk() >= g.batch;
            if (share) {
              g_tb = Tensor::empty({gout.numel()}, gout.dtype());
              to_tb(gm, 0, g.batch, g.out_channels, g.out_plane(), g_tb.data<T>());
              gm = g_tb.data<T>();
            }
            if (x.requires_grad()) {
              gx = Tensor::empty(x.shape(), x.dtype());
              conv_data_grad<T>(g, gm, weight.data<T>(), gx.data<T>(), share);
            }
            if (weight.requires_grad()) {
              gw = Tensor::empty(weight.shape(), weight.dtype());
              conv_col_products<T>(g, x.data<T>(), col.defined() ? col.data<T>() : nullptr, nullptr,
                                   nullptr, nullptr, gm, gw.data<T>(), nullptr, share);
            }
            if (bias.defined() && bias.requires_grad()) {
              gb = Tensor::empty(bias.shape(), bias.dtype());
              if (share) {  // rows of the TB layout are whole channels: one vectorised pass
                Eigen::Map<Eigen::Matrix<T, Eigen::Dynamic, 1>>(gb.data<T>(), g.out_channels) =
                    ConstMatrixMap<T>(gm, g.out_channels, g.batch * g.out_plane()).rowwise().sum();
              } else {
                bias_grad<T>(gout.data<T>(), g.batch, g.out_channels, g.out_plane(), gb.data<T>());
              }
            }
          });
          return Grads{gx, gw, gb};
        },
        op);
  }
  return out;
}

}  // namespace

Tensor conv1d(const Tensor& x, const Tensor& weight, const Tensor& bias,
              const Conv1dOptions& options) {
  const char* op = "conv1d";
  check_conv_inputs(x, weight, bias, 1, options.groups, weight.defined() ? weight.size(0) : 0, op);
  EFFLOW_CHECK(options.stride >= 1 && options.dilation >= 1 && options.padding >= 0)
      << op << ": stride " << options.stride << ", dilation " << options.dilation << ", padding "
      << options.padding;
  ConvGeometry g;
  g.batch_innermost = options.layout == SequenceLayout::kBatchInnermost;
  g.batch = x.size(g.batch_innermost ? 2 : 0);
  g.in_channels = x.size(g.batch_innermost ? 0 : 1);
  g.in_w = x.size(g.batch_innermost ? 1 : 2);
  g.out_channels = weight.size(0);
  g.kernel_w = weight.size(2);
  g.stride_w = options.stride;
  g.pad_w = options.padding;
  g.dil_w = options.dilation;
  g.groups = options.groups;
  EFFLOW_CHECK(g.in_channels == weight.size(1) * g.groups && g.out_channels % g.groups == 0)
      << op << ": input " << shape_string(x.shape()) << " and weight "
      << shape_string(weight.shape()) << " do not match with groups " << g.groups;
  g.out_w = conv_out_size(g.in_w, g.kernel_w, g.stride_w, g.pad_w, g.dil_w, op);
  check_batch_innermost(g, op);
  const Shape out_shape = g.batch_innermost ? Shape{g.out_channels, g.out_w, g.batch}
                                            : Shape{g.batch, g.out_channels, g.out_w};
  return convolution(x, weight, bias, g, out_shape, op);
}

Tensor conv2d(const Tensor& x, const Tensor& weight, const Tensor& bias,
              const Conv2dOptions& options) {
  const char* op = "conv2d";
  check_conv_inputs(x, weight, bias, 2, options.groups, weight.defined() ? weight.size(0) : 0, op);
  EFFLOW_CHECK(options.stride[0] >= 1 && options.stride[1] >= 1 && options.padding[0] >= 0 &&
               options.padding[1] >= 0)
      << op << ": bad stride or padding";
  ConvGeometry g;
  g.batch = x.size(0);
  g.in_channels = x.size(1);
  g.in_h = x.size(2);
  g.in_w = x.size(3);
  g.out_channels = weight.size(0);
  g.kernel_h = weight.size(2);
  g.kernel_w = weight.size(3);
  g.stride_h = options.stride[0];
  g.stride_w = options.stride[1];
  g.pad_h = options.padding[0];
  g.pad_w = options.padding[1];
  g.groups = options.groups;
  EFFLOW_CHECK(g.in_channels == weight.size(1) * g.groups && g.out_channels % g.groups == 0)
      << op << ": input " << shape_string(x.shape()) << " and weight "
      << shape_string(weight.shape()) << " do not match with groups " << g.groups;
  g.out_h = conv_out_size(g.in_h, g.kernel_h, g.stride_h, g.pad_h, 1, op);
  g.out_w = conv_out_size(g.in_w, g.kernel_w, g.stride_w, g.pad_w, 1, op);
  return convolution(x, weight, bias, g, {g.batch, g.out_channels, g.out_h, g.out_w}, op);
}

Tensor conv_transpose1d(const Tensor& x, const Tensor& weight, const Tensor& bias,
                        const ConvTranspose1dOptions& options) {
  const char* op = "conv_transpose1d";
  const int64_t groups = options.groups;
  check_conv_inputs(x, weight, bias, 1, groups,
                    weight.defined() && weight.dim() == 3 ? weight.size(1) * groups : 0, op);
  EFFLOW_CHECK(options.stride >= 1 && options.dilation >= 1 && options.padding >= 0 &&
               options.output_padding >= 0 &&
               options.output_padding < std::max(options.stride, options.dilation))
      << op << ": stride " << options.stride << ", dilation " << options.dilation << ", padding "
      << options.padding << ", output_padding " << options.output_padding
      << " (output_padding must be smaller than stride or dilation)";
  const bool batch_innermost = options.layout == SequenceLayout::kBatchInnermost;
  const int64_t channel_axis = batch_innermost ? 0 : 1;
  EFFLOW_CHECK(x.size(channel_axis) == weight.size(0) && x.size(channel_axis) % groups == 0)
      << op << ": input " << shape_string(x.shape()) << " and weight "
      << shape_string(weight.shape()) << " do not match with groups " << groups;
  // The geometry of the conv1d whose adjoint this is: its input is our output.
  ConvGeometry g;
  g.batch_innermost = batch_innermost;
  g.batch = x.size(batch_innermost ? 2 : 0);
  g.out_channels = x.size(channel_axis);
  g.out_w = x.size(batch_innermost ? 1 : 2);
  g.in_channels = weight.size(1) * groups;
  g.kernel_w = weight.size(2);
  g.stride_w = options.stride;
  g.pad_w = options.padding;
  g.dil_w = options.dilation;
  g.groups = groups;
  g.in_w = (g.out_w - 1) * g.stride_w - 2 * g.pad_w + g.dil_w * (g.kernel_w - 1) +
           options.output_padding + 1;
  EFFLOW_CHECK(g.in_w > 0) << op << ": output length " << g.in_w << " for input "
                           << shape_string(x.shape());
  check_batch_innermost(g, op);
  num_threads();
  Tensor out = Tensor::empty(batch_innermost ? Shape{g.in_channels, g.in_w, g.batch}
                                             : Shape{g.batch, g.in_channels, g.in_w},
                             x.dtype());
  // Batch innermost, a channel's row is all of its values: one "sample" of in_w * batch.
  const int64_t bias_samples = batch_innermost ? 1 : g.batch;
  const int64_t bias_plane = batch_innermost ? g.in_w * g.batch : g.in_w;
  dispatch_dtype(x.dtype(), [&]<class T>() {
    conv_data_grad<T>(g, x.data<T>(), weight.data<T>(), out.data<T>());
    if (bias.defined())
      add_channel_bias(bias.data<T>(), bias_samples, g.in_channels, bias_plane, out.data<T>());
  });
  if (needs_grad(x, weight, bias)) {
    record(
        out, {x, weight, bias},
        [x, weight, bias, g, bias_samples, bias_plane](const Tensor& gout) {
          Tensor gx, gw, gb;
          dispatch_dtype(gout.dtype(), [&]<class T>() {
            // One im2col of the output gradient serves both products.
            if (x.requires_grad()) gx = Tensor::empty(x.shape(), x.dtype());
            if (weight.requires_grad()) gw = Tensor::empty(weight.shape(), weight.dtype());
            if (gx.defined() || gw.defined()) {
              conv_col_products<T>(g, gout.data<T>(), nullptr, weight.data<T>(), nullptr,
                                   gx.defined() ? gx.data<T>() : nullptr, x.data<T>(),
                                   gw.defined() ? gw.data<T>() : nullptr, nullptr);
            }
            if (bias.defined() && bias.requires_grad()) {
              gb = Tensor::empty(bias.shape(), bias.dtype());
              bias_grad<T>(gout.data<T>(), bias_samples, g.in_channels, bias_plane, gb.data<T>());
            }
          });
          return Grads{gx, gw, gb};
        },
        op);
  }
  return out;
}

}  // namespace efflow
