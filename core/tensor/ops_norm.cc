// Group norm and layer norm with fused forward and backward kernels.
//
// Both normalise contiguous segments: a (sample, group) block of [C/groups, spatial] for group
// norm, a row of the last dimensions for layer norm. The forward saves the per-segment mean and
// reciprocal standard deviation; the backward is the closed form
//   dx = rstd * (dy*w - mean(dy*w) - xhat * mean(dy*w * xhat)),  xhat = (x - mean) * rstd,
// computed from per-channel sums of dy and dy*x in two passes over memory.
// Statistics use two passes (mean, then squared deviations) for accuracy in float32.
#include <Eigen/Core>
#include <algorithm>
#include <cmath>
#include <cstring>
#include <vector>

#include "efflow/tensor/ops.h"
#include "efflow/tensor/simd.h"
#include "efflow/tensor/tensor_impl.h"
#include "efflow/tensor/threads.h"

namespace efflow {
namespace {

constexpr int64_t kNormGrain = 1 << 13;  // elements per thread below which loops stay serial
// Partial-sum blocks of a reduction over `items` rows holding `elements` values in all: one per
// kNormGrain elements, at most kMaxReductionBlocks and `items`. A function of the sizes alone,
// so that a sum is bit-identical on every thread count (the threads share out the blocks).
constexpr int64_t kMaxReductionBlocks = 16;
int64_t reduction_blocks(int64_t items, int64_t elements) {
  return std::clamp<int64_t>(elements / kNormGrain, 1,
                             std::max<int64_t>(1, std::min(kMaxReductionBlocks, items)));
}

template <class T>
using ConstArrayMap = Eigen::Map<const Eigen::Array<T, Eigen::Dynamic, 1>>;
template <class T>
using ArrayMap = Eigen::Map<Eigen::Array<T, Eigen::Dynamic, 1>>;

// Mean and 1/sqrt(var + eps) (biased variance) of n contiguous values.
template <class T>
void moments(const T* x, int64_t n, double eps, T& mean, T& rstd) {
  ConstArrayMap<T> v(x, n);
  const T m = v.sum() / static_cast<T>(n);
  const T var = (v - m).square().sum() / static_cast<T>(n);
  mean = m;
  rstd = static_cast<T>(1.0 / std::sqrt(static_cast<double>(var) + eps));
}

int64_t segments_grain(int64_t segment_size) {
  return std::max<int64_t>(1, kNormGrain / std::max<int64_t>(1, segment_size));
}

// group_norm's checks shared by both layouts: the groups divide the channels, and the affine
// parameters are [C] of x's dtype.
void check_groups_and_affine(const Tensor& x, int64_t channels, int64_t groups,
                             const Tensor& weight, const Tensor& bias) {
  const char* op = "group_norm";
  EFFLOW_CHECK(groups >= 1 && channels % groups == 0)
      << op << ": " << channels << " channels do not split into " << groups << " groups";
  for (const Tensor* p : {&weight, &bias}) {
    if (!p->defined()) continue;
    check_same_dtype(x, *p, op);
    EFFLOW_CHECK(p->dim() == 1 && p->size(0) == channels)
        << op << ": affine parameter " << shape_string(p->shape()) << ", expected [" << channels
        << "]";
  }
}

// The forward of one group of group_norm_batch_innermost on the columns b0 .. b0 + lanes of V (a
// vector of Simd<T>, or T itself for one column): x and y are the group's [per_group * T, B]
// rows. Column sums give the mean and then the squared deviations (two passes, for accuracy in
// float32); then y = x * a + s with a = rstd * w[c] and s = b[c] - mean * a per channel.
template <class T, class V>
void normalize_group_columns(const T* x, int64_t c_begin, int64_t per_group, int64_t spatial,
                             int64_t batch, int64_t b0, T eps, const T* w, const T* b, T* mean,
                             T* rstd, T* y) {
  constexpr int kLanes = sizeof(V) / sizeof(T);
  auto load = [](const T* p) {
    V v;
    std::memcpy(&v, p, sizeof(V));
    return v;
  };
  auto store = [](T* p, V v) { std::memcpy(p, &v, sizeof(V)); };
  const int64_t rows = per_group * spatial;
  const T inv_n = T(1) / static_cast<T>(rows);
  V sum{};
  for (int64_t r = 0; r < rows; ++r) sum += load(x + r * batch + b0);
  const V m = sum * inv_n;
  V squares{};
  for (int64_t r = 0; r < rows; ++r) {
    const V d = load(x + r * batch + b0) - m;
    squares += d * d;
  }
  V inv_std;
  if constexpr (kLanes == 1) {
    inv_std = T(1) / std::sqrt(squares * inv_n + eps);
  } else {
    // Through memory and Eigen, whose square root is one vector instruction (GCC's vectors
    // have none; their lanes one by one stalled on every access).
    alignas(sizeof(V)) T lanes[kLanes];
    store(lanes, squares * inv_n + eps);
    Eigen::Map<Eigen::Array<T, Eigen::Dynamic, 1>> v(lanes, kLanes);
    v = v.sqrt().inverse();
    inv_std = load(lanes);
  }
  store(mean + b0, m);
  store(rstd + b0, inv_std);
  for (int64_t c = 0; c < per_group; ++c) {
    const V a = inv_std * (w ? w[c_begin + c] : T(1));
    const V shift = (b ? b[c_begin + c] : T(0)) - m * a;
    for (int64_t t = 0; t < spatial; ++t) {
      const int64_t at = (c * spatial + t) * batch + b0;
      store(y + at, load(x + at) * a + shift);
    }
  }
}

// Group norm of x [C, T, B] (batch innermost). Group g is the contiguous block of rows
// [g * per_group * T, (g + 1) * per_group * T), each row B values: its statistics are column
// sums over those rows, every loop runs along the batch. The threads share out whole groups, so
// the values do not depend on the thread count.
Tensor group_norm_batch_innermost(const Tensor& x, int64_t groups, const Tensor& weight,
                                  const Tensor& bias, double eps) {
  const char* op = "group_norm";
  EFFLOW_CHECK(x.dim() == 3) << op << ": the batch-innermost layout expects [C, T, B], got "
                             << shape_string(x.shape());
  const int64_t channels = x.size(0), spatial = x.size(1), batch = x.size(2);
  check_groups_and_affine(x, channels, groups, weight, bias);
  const int64_t per_group = channels / groups, rows = per_group * spatial;
  const int64_t grain = segments_grain(rows * batch);
  Tensor out = Tensor::empty(x.shape(), x.dtype());
  Tensor stats = Tensor::empty({2, groups, batch}, x.dtype());  // mean, rstd per (group, sample)
  dispatch_dtype(x.dtype(), [&]<class T>() {
    const T* xp = x.data<T>();
    T* yp = out.data<T>();
    T* mean_p = stats.data<T>();
    T* rstd_p = mean_p + groups * batch;
    const T* w = weight.defined() ? weight.data<T>() : nullptr;
    const T* b = bias.defined() ? bias.data<T>() : nullptr;
    // Whole vectors along the batch; when it is not a multiple of one, the last vector overlaps
    // the one before and writes those columns again with the same values.
    using Vec = typename detail::Simd<T>::Vec;
    constexpr int64_t kLanes = detail::Simd<T>::kLanes;
    parallel_for(groups, grain, [&](int64_t g0, int64_t g1) {
      for (int64_t g = g0; g < g1; ++g) {
        auto columns = [&]<class V>(int64_t b0) {
          const int64_t at = g * rows * batch;
          normalize_group_columns<T, V>(xp + at, g * per_group, per_group, spatial, batch, b0,
                                        static_cast<T>(eps), w, b, mean_p + g * batch,
                                        rstd_p + g * batch, yp + at);
        };
        if (batch < kLanes) {
          for (int64_t b0 = 0; b0 < batch; ++b0) columns.template operator()<T>(b0);
          continue;
        }
        for (int64_t b0 = 0; b0 + kLanes <= batch; b0 += kLanes)
          columns.template operator()<Vec>(b0);
        if (batch % kLanes) columns.template operator()<Vec>(batch - kLanes);
      }
    });
  });
  if (needs_grad(x, weight, bias)) {
    record(
        out, {x, weight, bias},
        [x, weight, bias, stats, groups, per_group, spatial, batch, rows,
         grain](const Tensor& gout) {
          Tensor gx, gw, gb;
          if (x.requires_grad()) gx = Tensor::empty(x.shape(), x.dtype());
          const bool want_w = weight.defined() && weight.requires_grad();
          const bool want_b = bias.defined() && bias.requires_grad();
          if (want_w) gw = Tensor::empty(weight.shape(), weight.dtype());
          if (want_b) gb = Tensor::empty(bias.shape(), bias.dtype());
          dispatch_dtype(gout.dtype(), [&]<class T>() {
            using Array = Eigen::Array<T, Eigen::Dynamic, 1>;
            const T* xp = x.data<T>();
            const T* dy = gout.data<T>();
            const T* mean_p = stats.data<T>();
            const T* rstd_p = mean_p + groups * batch;
            const T* w = weight.defined() ? weight.data<T>() : nullptr;
            T* dx = gx.defined() ? gx.data<T>() : nullptr;
            const T inv_n = T(1) / static_cast<T>(rows);
            parallel_for(groups, grain, [&](int64_t g0, int64_t g1) {
              Array e1(batch), e2(batch), c2(batch), c3(batch);
              for (int64_t g = g0; g < g1; ++g) {
                ConstArrayMap<T> mean(mean_p + g * batch, batch), rstd(rstd_p + g * batch, batch);
                auto row = [&](const T* base, int64_t c, int64_t t) {
                  return ConstArrayMap<T>(base + (c * spatial + t) * batch, batch);
                };
                const int64_t c_begin = g * per_group, c_end = c_begin + per_group;
                for (int64_t c = c_begin; c < c_end; ++c) {
                  if (!want_w && !want_b) break;
                  T sum_w = 0, sum_b = 0;
                  for (int64_t t = 0; t < spatial; ++t) {
                    const auto d = row(dy, c, t);
                    if (want_w) sum_w += (d * (row(xp, c, t) - mean) * rstd).sum();
                    if (want_b) sum_b += d.sum();
                  }
                  if (want_w) gw.data<T>()[c] = sum_w;
                  if (want_b) gb.data<T>()[c] = sum_b;
                }
                if (!dx) continue;
                // dx = rstd*w*dy + c2*x + c3 with e1 = mean(w dy), e2 = mean(w dy xhat).
                e1.setZero();
                e2.setZero();
                for (int64_t c = c_begin; c < c_end; ++c) {
                  const T wc = w ? w[c] : T(1);
                  for (int64_t t = 0; t < spatial; ++t) {
                    const auto wd = row(dy, c, t) * wc;
                    e1 += wd;
                    e2 += wd * row(xp, c, t);
                  }
                }
                e1 *= inv_n;
                e2 = (e2 * inv_n - mean * e1) * rstd;
                c2 = -rstd * rstd * e2;
                c3 = -rstd * e1 - c2 * mean;
                for (int64_t c = c_begin; c < c_end; ++c) {
                  const T wc = w ? w[c] : T(1);
                  for (int64_t t = 0; t < spatial; ++t) {
                    ArrayMap<T>(dx + (c * spatial + t) * batch, batch) =
                        row(dy, c, t) * rstd * wc + row(xp, c, t) * c2 + c3;
                  }
                }
              }
            });
          });
          return Grads{gx, gw, gb};
        },
        "group_norm");
  }
  return out;
}

}  // namespace

Tensor group_norm(const Tensor& x, int64_t groups, const Tensor& weight, const Tensor& bias,
                  double eps, SequenceLayout layout) {
  if (layout == SequenceLayout::kBatchInnermost)
    return group_norm_batch_innermost(x, groups, weight, bias, eps);
  const char* op = "group_norm";
  EFFLOW_CHECK(x.dim() >= 2) << op << ": expects [B, C, ...], got " << shape_string(x.shape());
  const int64_t batch = x.size(0), channels = x.size(1);
  check_groups_and_affine(x, channels, groups, weight, bias);
  const int64_t spatial = channels == 0 || batch == 0 ? 0 : x.numel() / (batch * channels);
  const int64_t per_group = channels / groups;
  const int64_t segment = per_group * spatial;
  const int64_t segments = batch * groups;
  Tensor out = Tensor::empty(x.shape(), x.dtype());
  Tensor stats = Tensor::empty({2, segments}, x.dtype());  // mean, rstd
  dispatch_dtype(x.dtype(), [&]<class T>() {
    const T* xp = x.data<T>();
    T* yp = out.data<T>();
    T* mean = stats.data<T>();
    T* rstd = mean + segments;
    const T* w = weight.defined() ? weight.data<T>() : nullptr;
    const T* b = bias.defined() ? bias.data<T>() : nullptr;
    // Short rows (the UNet's T = 4..16): the affine parameters repeated over the positions
    // let one loop cover a whole segment. Long rows (images) loop per channel.
    const bool expand = spatial < 64 && (w || b);
    // Tensors, not Eigen arrays: their memory comes from the storage cache, so a repeated
    // forward pass does not call malloc.
    const int64_t expanded = expand ? channels * spatial : 0;
    Tensor expanded_storage;
    if (expand) expanded_storage = Tensor::empty({2 * expanded}, x.dtype());
    T* expanded_data = expand ? expanded_storage.data<T>() : nullptr;
    ArrayMap<T> w_expanded(expanded_data, expanded);
    ArrayMap<T> b_expanded(expand ? expanded_data + expanded : nullptr, expanded);
    if (expand) {
      w_expanded.setOnes();
      b_expanded.setZero();
      for (int64_t c = 0; c < channels; ++c) {
        if (w) w_expanded.segment(c * spatial, spatial).setConstant(w[c]);
        if (b) b_expanded.segment(c * spatial, spatial).setConstant(b[c]);
      }
    }
    parallel_for(segments, segments_grain(segment), [&](int64_t s0, int64_t s1) {
      for (int64_t s = s0; s < s1; ++s) {
        const int64_t c0 = (s % groups) * per_group;
        moments(xp + s * segment, segment, eps, mean[s], rstd[s]);
        ConstArrayMap<T> v(xp + s * segment, segment);
        ArrayMap<T> y(yp + s * segment, segment);
        if (expand) {
          const int64_t off = c0 * spatial;
          y = (v - mean[s]) * rstd[s] * w_expanded.segment(off, segment) +
              b_expanded.segment(off, segment);
          continue;
        }
        if (!w && !b) {
          y = (v - mean[s]) * rstd[s];
          continue;
        }
        for (int64_t c = 0; c < per_group; ++c) {  // y = x * scale + shift per channel
          const T scale = rstd[s] * (w ? w[c0 + c] : T(1));
          const T shift = (b ? b[c0 + c] : T(0)) - mean[s] * scale;
          ArrayMap<T>(yp + s * segment + c * spatial, spatial) =
              ConstArrayMap<T>(xp + s * segment + c * spatial, spatial) * scale + shift;
        }
      }
    });
  });
  if (needs_grad(x, weight, bias)) {
    record(
        out, {x, weight, bias},
        [x, weight, bias, stats, groups, channels, spatial, segment, segments](const Tensor& gout) {
          Tensor gx, gw, gb;
          dispatch_dtype(gout.dtype(), [&]<class T>() {
            using Array = Eigen::Array<T, Eigen::Dynamic, 1>;
            const T* xp = x.data<T>();
            const T* dy = gout.data<T>();
            const T* mean = stats.data<T>();
            const T* rstd = mean + segments;
            // The weight repeated over the spatial positions ([C*spatial]), so that every loop
            // below runs over a whole contiguous segment (the UNet's rows are only 4..16 long).
            Array w_expanded = Array::Ones(channels * spatial);
            if (weight.defined()) {
              const T* w = weight.data<T>();
              for (int64_t c = 0; c < channels; ++c)
                w_expanded.segment(c * spatial, spatial).setConstant(w[c]);
            }
            if (x.requires_grad()) gx = Tensor::empty(x.shape(), x.dtype());
            T* dx = gx.defined() ? gx.data<T>() : nullptr;
            const bool want_w = weight.defined() && weight.requires_grad();
            const bool want_b = bias.defined() && bias.requires_grad();
            const T inv_n = T(1) / static_cast<T>(segment);
            // dw and db as sums over samples of dy*xhat and dy per (channel, position); each
            // block of samples keeps its own partial sums. The blocks depend on the sizes only,
            // not on the thread count, so the sums are the same on any number of threads.
            const int64_t blocks =
                (want_w || want_b) ? reduction_blocks(segments, segments * segment) : 1;
            std::vector<Array> part_w(blocks), part_b(blocks);
            parallel_for(blocks, 1, [&](int64_t k0, int64_t k1) {
              for (int64_t k = k0; k < k1; ++k) {
                if (want_w) part_w[k].setZero(channels * spatial);
                if (want_b) part_b[k].setZero(channels * spatial);
                for (int64_t s = segments * k / blocks; s < segments * (k + 1) / blocks; ++s) {
                  const int64_t group_offset = (s % groups) * segment;
                  ConstArrayMap<T> g(dy + s * segment, segment), v(xp + s * segment, segment);
                  const auto wseg = w_expanded.segment(group_offset, segment);
                  if (dx) {
                    // dx = rstd*w*dy + c2*x + c3 with e1 = mean(w dy), e2 = mean(w dy xhat).
                    const T e1 = (wseg * g).sum() * inv_n;
                    const T e2 = ((wseg * g * v).sum() * inv_n - mean[s] * e1) * rstd[s];
                    const T c2 = -rstd[s] * rstd[s] * e2;
                    const T c3 = -rstd[s] * e1 - c2 * mean[s];
                    ArrayMap<T>(dx + s * segment, segment) = wseg * g * rstd[s] + v * c2 + c3;
                  }
                  if (want_w)
                    part_w[k].segment(group_offset, segment) += g * (v - mean[s]) * rstd[s];
                  if (want_b) part_b[k].segment(group_offset, segment) += g;
                }
              }
            });
            auto per_channel = [&](std::vector<Array>& parts, Tensor& result, const Tensor& like) {
              for (int64_t k = 1; k < blocks; ++k) parts[0] += parts[k];
              result = Tensor::empty(like.shape(), like.dtype());
              T* r = result.data<T>();
              for (int64_t c = 0; c < channels; ++c)
                r[c] = parts[0].segment(c * spatial, spatial).sum();
            };
            if (want_w) per_channel(part_w, gw, weight);
            if (want_b) per_channel(part_b, gb, bias);
          });
          return Grads{gx, gw, gb};
        },
        "group_norm");
  }
  return out;
}

Tensor layer_norm(const Tensor& x, int64_t normalized_dims, const Tensor& weight,
                  const Tensor& bias, double eps) {
  const char* op = "layer_norm";
  EFFLOW_CHECK(normalized_dims >= 1 && normalized_dims <= x.dim())
      << op << ": normalized_dims " << normalized_dims << " for input " << shape_string(x.shape());
  const Shape normalized(x.shape().end() - normalized_dims, x.shape().end());
  for (const Tensor* p : {&weight, &bias}) {
    if (!p->defined()) continue;
    check_same_dtype(x, *p, op);
    EFFLOW_CHECK(p->shape() == normalized)
        << op << ": affine parameter " << shape_string(p->shape()) << ", expected "
        << shape_string(normalized);
  }
  const int64_t n = shape_numel(normalized);
  const int64_t rows = n == 0 ? 0 : x.numel() / n;
  Tensor out = Tensor::empty(x.shape(), x.dtype());
  Tensor stats = Tensor::empty({2, rows}, x.dtype());
  dispatch_dtype(x.dtype(), [&]<class T>() {
    const T* xp = x.data<T>();
    T* yp = out.data<T>();
    T* mean = stats.data<T>();
    T* rstd = mean + rows;
    const T* w = weight.defined() ? weight.data<T>() : nullptr;
    const T* b = bias.defined() ? bias.data<T>() : nullptr;
    parallel_for(rows, segments_grain(n), [&](int64_t r0, int64_t r1) {
      for (int64_t r = r0; r < r1; ++r) {
        moments(xp + r * n, n, eps, mean[r], rstd[r]);
        ArrayMap<T> y(yp + r * n, n);
        y = (ConstArrayMap<T>(xp + r * n, n) - mean[r]) * rstd[r];
        if (w) y *= ConstArrayMap<T>(w, n);
        if (b) y += ConstArrayMap<T>(b, n);
      }
    });
  });
  if (needs_grad(x, weight, bias)) {
    record(
        out, {x, weight, bias},
        [x, weight, bias, stats, rows, n](const Tensor& gout) {
          Tensor gx, gw, gb;
          dispatch_dtype(gout.dtype(), [&]<class T>() {
            const T* xp = x.data<T>();
            const T* dy = gout.data<T>();
            const T* mean = stats.data<T>();
            const T* rstd = mean + rows;
            const T* w = weight.defined() ? weight.data<T>() : nullptr;
            if (x.requires_grad()) {
              gx = Tensor::empty(x.shape(), x.dtype());
              T* dx = gx.data<T>();
              const T inv_n = T(1) / static_cast<T>(n);
              parallel_for(rows, segments_grain(2 * n), [&](int64_t r0, int64_t r1) {
                Eigen::Array<T, Eigen::Dynamic, 1> dyw(n), xhat(n);
                for (int64_t r = r0; r < r1; ++r) {
                  ConstArrayMap<T> g(dy + r * n, n);
                  xhat = (ConstArrayMap<T>(xp + r * n, n) - mean[r]) * rstd[r];
                  if (w) {
                    dyw = g * ConstArrayMap<T>(w, n);
                  } else {
                    dyw = g;
                  }
                  const T e1 = dyw.sum() * inv_n, e2 = (dyw * xhat).sum() * inv_n;
                  ArrayMap<T>(dx + r * n, n) = (dyw - e1 - xhat * e2) * rstd[r];
                }
              });
            }
            const bool want_w = weight.defined() && weight.requires_grad();
            const bool want_b = bias.defined() && bias.requires_grad();
            if (want_w || want_b) {
              // Column sums over rows, in independent row blocks that are added at the end
              // (blocks by size only, as above).
              const int64_t blocks = reduction_blocks(rows, rows * n);
              std::vector<Eigen::Array<T, Eigen::Dynamic, 1>> part_w(blocks), part_b(blocks);
              parallel_for(blocks, 1, [&](int64_t k0, int64_t k1) {
                for (int64_t k = k0; k < k1; ++k) {
                  part_w[k].setZero(n);
                  part_b[k].setZero(n);
                  for (int64_t r = rows * k / blocks; r < rows * (k + 1) / blocks; ++r) {
                    ConstArrayMap<T> g(dy + r * n, n);
                    if (want_w)
                      part_w[k] += g * (ConstArrayMap<T>(xp + r * n, n) - mean[r]) * rstd[r];
                    if (want_b) part_b[k] += g;
                  }
                }
              });
              for (int64_t k = 1; k < blocks; ++k) {
                part_w[0] += part_w[k];
                part_b[0] += part_b[k];
              }
              if (want_w) {
                gw = Tensor::empty(weight.shape(), weight.dtype());
                ArrayMap<T>(gw.data<T>(), n) = part_w[0];
              }
              if (want_b) {
                gb = Tensor::empty(bias.shape(), bias.dtype());
                ArrayMap<T>(gb.data<T>(), n) = part_b[0];
              }
            }
          });
          return Grads{gx, gw, gb};
        },
        "layer_norm");
  }
  return out;
}

}  // namespace efflow
