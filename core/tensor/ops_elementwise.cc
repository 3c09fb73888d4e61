// Elementwise ops. Unary ops compute their derivative in one fused pass from the saved input
// (or output), so a backward costs one loop, not a chain of small ops.
#include <Eigen/Core>
#include <algorithm>
#include <cmath>

#include "efflow/tensor/elementwise.h"
#include "efflow/tensor/ops.h"
#include "efflow/tensor/transpose_tiles.h"

namespace efflow {

Shape broadcast_shapes(const Shape& a, const Shape& b, const char* op) {
  const size_t dims = std::max(a.size(), b.size());
  Shape out(dims);
  for (size_t i = 0; i < dims; ++i) {
    const int64_t da = i < dims - a.size() ? 1 : a[i - (dims - a.size())];
    const int64_t db = i < dims - b.size() ? 1 : b[i - (dims - b.size())];
    EFFLOW_CHECK(da == db || da == 1 || db == 1) << op << ": shapes " << shape_string(a) << " and "
                                                 << shape_string(b) << " do not broadcast";
    out[i] = da == 1 ? db : da;
  }
  return out;
}

// ---------------------------------------------------------------- binary
Tensor add(const Tensor& a, const Tensor& b) {
  Tensor out = binary_map(
      a, b, [](auto x, auto y) { return x + y; }, "add");
  if (needs_grad(a, b)) {
    record(
        out, {a, b},
        [sa = a.shape(), sb = b.shape()](const Tensor& g) -> Grads {
          return {sum_to_shape(g, sa), sum_to_shape(g, sb)};
        },
        "add");
  }
  return out;
}

Tensor sub(const Tensor& a, const Tensor& b) {
  Tensor out = binary_map(
      a, b, [](auto x, auto y) { return x - y; }, "sub");
  if (needs_grad(a, b)) {
    record(
        out, {a, b},
        [sa = a.shape(), sb = b.shape()](const Tensor& g) -> Grads {
          return {sum_to_shape(g, sa), sum_to_shape(neg(g), sb)};
        },
        "sub");
  }
  return out;
}

Tensor mul(const Tensor& a, const Tensor& b) {
  Tensor out = binary_map(
      a, b, [](auto x, auto y) { return x * y; }, "mul");
  if (needs_grad(a, b)) {
    record(
        out, {a, b},
        [a, b](const Tensor& g) -> Grads {
          return {a.requires_grad() ? sum_to_shape(mul(g, b), a.shape()) : Tensor(),
                  b.requires_grad() ? sum_to_shape(mul(g, a), b.shape()) : Tensor()};
        },
        "mul");
  }
  return out;
}

Tensor div(const Tensor& a, const Tensor& b) {
  Tensor out = binary_map(
      a, b, [](auto x, auto y) { return x / y; }, "div");
  if (needs_grad(a, b)) {
    record(
        out, {a, b},
        [a, b, out = out.detach()](const Tensor& g) -> Grads {
          Tensor ga = a.requires_grad() ? sum_to_shape(div(g, b), a.shape()) : Tensor();
          Tensor gb;
          if (b.requires_grad()) {
            // d(a/b)/db = -(a/b)/b
            gb = sum_to_shape(neg(div(mul(g, out), b)), b.shape());
          }
          return {ga, gb};
        },
        "div");
  }
  return out;
}

namespace {
// film of x [C, T, B] (batch innermost). embed [B, 2C] is transposed once to [2C, B], so that
// each row of x meets its channel's scales and shifts as B contiguous values.
Tensor film_batch_innermost(const Tensor& x, const Tensor& embed) {
  const char* op = "film";
  check_same_dtype(x, embed, op);
  EFFLOW_CHECK(x.dim() == 3 && embed.dim() == 2 && embed.size(0) == x.size(2) &&
               embed.size(1) == 2 * x.size(0))
      << op << ": expects x [C, T, B] and embed [B, 2C] (batch innermost), got "
      << shape_string(x.shape()) << " and " << shape_string(embed.shape());
  const int64_t channels = x.size(0), spatial = x.size(1), batch = x.size(2);
  const int64_t grain =
      std::max<int64_t>(1, kElementwiseGrain / std::max<int64_t>(1, spatial * batch));
  // et[j][b] = embed[b][j]: rows 0..C-1 the scales, C..2C-1 the shifts.
  Tensor et = Tensor::empty({2 * channels, batch}, x.dtype());
  Tensor out = Tensor::empty(x.shape(), x.dtype());
  dispatch_dtype(x.dtype(), [&]<class T>() {
    using Map = Eigen::Map<const Eigen::Array<T, Eigen::Dynamic, 1>>;
    using MutableMap = Eigen::Map<Eigen::Array<T, Eigen::Dynamic, 1>>;
    T* etp = et.data<T>();
    detail::transpose_add(embed.data<T>(), 2 * channels, batch, 2 * channels, T(0), etp, batch);
    const T* xp = x.data<T>();
    T* y = out.data<T>();
    parallel_for(channels, grain, [&](int64_t c0, int64_t c1) {
      for (int64_t c = c0; c < c1; ++c) {
        const Map scale(etp + c * batch, batch), shift(etp + (channels + c) * batch, batch);
        for (int64_t t = 0; t < spatial; ++t) {
          const int64_t at = (c * spatial + t) * batch;
          MutableMap(y + at, batch) = Map(xp + at, batch) * scale + shift;
        }
      }
    });
  });
  if (needs_grad(x, embed)) {
    record(
        out, {x, embed},
        [x, embed, et, channels, spatial, batch, grain](const Tensor& g) -> Grads {
          Tensor gx, ge, get;  // get: the embedding's gradient as [2C, B], transposed at the end
          if (x.requires_grad()) gx = Tensor::empty(x.shape(), x.dtype());
          if (embed.requires_grad()) {
            ge = Tensor::empty(embed.shape(), embed.dtype());
            get = Tensor::empty({2 * channels, batch}, embed.dtype());
          }
          dispatch_dtype(g.dtype(), [&]<class T>() {
            using Map = Eigen::Map<const Eigen::Array<T, Eigen::Dynamic, 1>>;
            using MutableMap = Eigen::Map<Eigen::Array<T, Eigen::Dynamic, 1>>;
            const T* gp = g.data<T>();
            const T* xp = x.data<T>();
            const T* etp = et.data<T>();
            T* gxp = gx.defined() ? gx.data<T>() : nullptr;
            T* getp = get.defined() ? get.data<T>() : nullptr;
            parallel_for(channels, grain, [&](int64_t c0, int64_t c1) {
              for (int64_t c = c0; c < c1; ++c) {
                const Map scale(etp + c * batch, batch);
                // This channel's rows of the [2C, B] embedding gradient.
                T* scale_grad = getp ? getp + c * batch : nullptr;
                T* shift_grad = getp ? getp + (channels + c) * batch : nullptr;
                if (getp) {
                  std::fill(scale_grad, scale_grad + batch, T(0));
                  std::fill(shift_grad, shift_grad + batch, T(0));
                }
                for (int64_t t = 0; t < spatial; ++t) {
                  const int64_t at = (c * spatial + t) * batch;
                  const Map gr(gp + at, batch);
                  if (gxp) MutableMap(gxp + at, batch) = gr * scale;
                  if (getp) {
                    MutableMap(scale_grad, batch) += gr * Map(xp + at, batch);
                    MutableMap(shift_grad, batch) += gr;
                  }
                }
              }
            });
            if (getp) {
              detail::transpose_add(getp, batch, 2 * channels, batch, T(0), ge.data<T>(),
                                    2 * channels);
            }
          });
          return {gx, ge};
        },
        op);
  }
  return out;
}
}  // namespace

Tensor film(const Tensor& x, const Tensor& embed, SequenceLayout layout) {
  if (layout == SequenceLayout::kBatchInnermost) return film_batch_innermost(x, embed);
  const char* op = "film";
  check_same_dtype(x, embed, op);
  EFFLOW_CHECK(x.dim() >= 2 && embed.dim() == 2 && embed.size(0) == x.size(0) &&
               embed.size(1) == 2 * x.size(1))
      << op << ": expects x [B, C, ...] and embed [B, 2C], got " << shape_string(x.shape())
      << " and " << shape_string(embed.shape());
  const int64_t batch = x.size(0), channels = x.size(1);
  const int64_t rows = batch * channels, run = rows == 0 ? 0 : x.numel() / rows;
  const int64_t grain = std::max<int64_t>(1, kElementwiseGrain / std::max<int64_t>(1, run));
  // Row r = (b, c) of x has its scale at embed[b, c] and its shift at embed[b, C + c].
  auto scale_at = [channels](int64_t r) { return (r / channels) * 2 * channels + r % channels; };
  Tensor out = Tensor::empty(x.shape(), x.dtype());
  dispatch_dtype(x.dtype(), [&]<class T>() {
    const T* xp = x.data<T>();
    const T* e = embed.data<T>();
    T* y = out.data<T>();
    parallel_for(rows, grain, [&](int64_t r0, int64_t r1) {
      for (int64_t r = r0; r < r1; ++r) {
        const int64_t at = scale_at(r);
        const T s = e[at], t = e[at + channels];
        const T* in = xp + r * run;
        T* o = y + r * run;
        for (int64_t j = 0; j < run; ++j) o[j] = in[j] * s + t;
      }
    });
  });
  if (needs_grad(x, embed)) {
    record(
        out, {x, embed},
        [x, embed, channels, rows, run, grain, scale_at](const Tensor& g) -> Grads {
          Tensor gx, ge;
          if (x.requires_grad()) gx = Tensor::empty(x.shape(), x.dtype());
          if (embed.requires_grad()) ge = Tensor::empty(embed.shape(), embed.dtype());
          dispatch_dtype(g.dtype(), [&]<class T>() {
            const T* gp = g.data<T>();
            const T* xp = x.data<T>();
            const T* e = embed.data<T>();
            T* gxp = gx.defined() ? gx.data<T>() : nullptr;
            T* gep = ge.defined() ? ge.data<T>() : nullptr;
            parallel_for(rows, grain, [&](int64_t r0, int64_t r1) {
              for (int64_t r = r0; r < r1; ++r) {
                const T* gr = gp + r * run;
                const int64_t at = scale_at(r);
                if (gxp) {
                  const T s = e[at];
                  T* o = gxp + r * run;
                  for (int64_t j = 0; j < run; ++j) o[j] = gr[j] * s;
                }
                if (gep) {
                  const T* in = xp + r * run;
                  T scale_grad = 0, shift_grad = 0;
                  for (int64_t j = 0; j < run; ++j) {
                    scale_grad += gr[j] * in[j];
                    shift_grad += gr[j];
                  }
                  gep[at] = scale_grad;
                  gep[at + channels] = shift_grad;
                }
              }
            });
          });
          return {gx, ge};
        },
        op);
  }
  return out;
}

namespace {
Tensor select_by(const Tensor& a, const Tensor& b, bool take_max, const char* op) {
  Tensor out = binary_map(
      a, b, [take_max](auto x, auto y) { return take_max ? (x >= y ? x : y) : (x <= y ? x : y); },
      op);
  if (needs_grad(a, b)) {
    record(
        out, {a, b},
        [a, b, take_max](const Tensor& g) -> Grads {
          // Ties send the gradient to a (consistent with the forward pick).
          Tensor mask_a = binary_map(
              a, b,
              [take_max](auto x, auto y) {
                return static_cast<decltype(x)>(take_max ? x >= y : x <= y);
              },
              "select mask");
          Tensor ga = sum_to_shape(mul(g, mask_a), a.shape());
          Tensor gb = sum_to_shape(mul(g, 1.0 - mask_a), b.shape());
          return {ga, gb};
        },
        op);
  }
  return out;
}
}  // namespace

Tensor maximum(const Tensor& a, const Tensor& b) { return select_by(a, b, true, "maximum"); }
Tensor minimum(const Tensor& a, const Tensor& b) { return select_by(a, b, false, "minimum"); }

Tensor add_scalar(const Tensor& a, double s) {
  Tensor out = unary_map(a, [s](auto x) { return x + static_cast<decltype(x)>(s); });
  if (needs_grad(a))
    record(
        out, {a}, [](const Tensor& g) -> Grads { return {g}; }, "add_scalar");
  return out;
}

Tensor mul_scalar(const Tensor& a, double s) {
  Tensor out = unary_map(a, [s](auto x) { return x * static_cast<decltype(x)>(s); });
  if (needs_grad(a)) {
    record(
        out, {a}, [s](const Tensor& g) -> Grads { return {mul_scalar(g, s)}; }, "mul_scalar");
  }
  return out;
}

Tensor operator-(double s, const Tensor& a) { return add_scalar(neg(a), s); }

// ---------------------------------------------------------------- unary
namespace {

// Records a unary op whose input gradient is g * derivative(x, y) for input x, output y.
template <class D>
void record_unary(Tensor& out, const Tensor& a, D derivative, const char* op) {
  record(
      out, {a},
      [a, y = out.detach(), derivative](const Tensor& g) -> Grads {
        Tensor gin = Tensor::empty(g.shape(), g.dtype());
        dispatch_dtype(g.dtype(), [&]<class T>() {
          const T* gp = g.data<T>();
          const T* xp = a.data<T>();
          const T* yp = y.data<T>();
          T* gi = gin.data<T>();
          parallel_for(g.numel(), kElementwiseGrain, [&](int64_t begin, int64_t end) {
            for (int64_t i = begin; i < end; ++i) gi[i] = gp[i] * derivative(xp[i], yp[i]);
          });
        });
        return {gin};
      },
      op);
}

template <class F, class D>
Tensor unary_op(const Tensor& a, F f, D derivative, const char* op) {
  Tensor out = unary_map(a, f);
  if (needs_grad(a)) record_unary(out, a, derivative, op);
  return out;
}

template <class T>
T stable_softplus(T x) {
  // log(1 + e^x) = max(x, 0) + log1p(e^-|x|); PyTorch switches to x above 20 as well.
  return x > T(20) ? x : std::max(x, T(0)) + std::log1p(std::exp(-std::abs(x)));
}
template <class T>
T stable_sigmoid(T x) {
  if (x >= 0) return T(1) / (T(1) + std::exp(-x));
  const T e = std::exp(x);
  return e / (T(1) + e);
}

}  // namespace

Tensor neg(const Tensor& a) {
  Tensor out = unary_map(a, [](auto x) { return -x; });
  if (needs_grad(a))
    record(
        out, {a}, [](const Tensor& g) -> Grads { return {neg(g)}; }, "neg");
  return out;
}

Tensor exp(const Tensor& a) {
  return unary_op(
      a, [](auto x) { return std::exp(x); }, [](auto, auto y) { return y; }, "exp");
}

Tensor log(const Tensor& a) {
  return unary_op(
      a, [](auto x) { return std::log(x); }, [](auto x, auto) { return 1 / x; }, "log");
}

Tensor sqrt(const Tensor& a) {
  return unary_op(
      a, [](auto x) { return std::sqrt(x); },
      [](auto, auto y) { return static_cast<decltype(y)>(0.5) / y; }, "sqrt");
}

Tensor abs(const Tensor& a) {
  return unary_op(
      a, [](auto x) { return std::abs(x); },
      [](auto x, auto) {
        using T = decltype(x);
        return x > 0 ? T(1) : (x < 0 ? T(-1) : T(0));
      },
      "abs");
}

Tensor square(const Tensor& a) {
  return unary_op(
      a, [](auto x) { return x * x; }, [](auto x, auto) { return 2 * x; }, "square");
}

Tensor sin(const Tensor& a) {
  return unary_op(
      a, [](auto x) { return std::sin(x); }, [](auto x, auto) { return std::cos(x); }, "sin");
}

Tensor cos(const Tensor& a) {
  return unary_op(
      a, [](auto x) { return std::cos(x); }, [](auto x, auto) { return -std::sin(x); }, "cos");
}

Tensor pow(const Tensor& a, double exponent) {
  return unary_op(
      a, [exponent](auto x) { return std::pow(x, static_cast<decltype(x)>(exponent)); },
      [exponent](auto x, auto) {
        using T = decltype(x);
        return static_cast<T>(exponent) * std::pow(x, static_cast<T>(exponent - 1));
      },
      "pow");
}

Tensor clamp(const Tensor& a, double low, double high) {
  EFFLOW_CHECK(low <= high) << "clamp: low " << low << " > high " << high;
  return unary_op(
      a,
      [low, high](auto x) {
        using T = decltype(x);
        return std::min(std::max(x, static_cast<T>(low)), static_cast<T>(high));
      },
      [low, high](auto x, auto) {
        using T = decltype(x);
        return (x >= static_cast<T>(low) && x <= static_cast<T>(high)) ? T(1) : T(0);
      },
      "clamp");
}

Tensor relu(const Tensor& a) {
  return unary_op(
      a, [](auto x) { return x > 0 ? x : decltype(x)(0); },
      [](auto x, auto) { return x > 0 ? decltype(x)(1) : decltype(x)(0); }, "relu");
}

Tensor tanh(const Tensor& a) {
  return unary_op(
      a, [](auto x) { return std::tanh(x); }, [](auto, auto y) { return 1 - y * y; }, "tanh");
}

Tensor sigmoid(const Tensor& a) {
  return unary_op(
      a, [](auto x) { return stable_sigmoid(x); }, [](auto, auto y) { return y * (1 - y); },
      "sigmoid");
}

Tensor softplus(const Tensor& a) {
  return unary_op(
      a, [](auto x) { return stable_softplus(x); },
      [](auto x, auto) { return x > 20 ? decltype(x)(1) : stable_sigmoid(x); }, "softplus");
}

Tensor silu(const Tensor& a) {
  return unary_op(
      a, [](auto x) { return x * stable_sigmoid(x); },
      [](auto x, auto) {
        const auto s = stable_sigmoid(x);
        return s * (1 + x * (1 - s));
      },
      "silu");
}

// Mish with one exp and Eigen's vectorised exp (it dominates the UNet's elementwise cost):
//   e = exp(min(x, 20)), n = e (e + 2), tanh(softplus(x)) = n / (n + 2),
//   mish(x) = x n / (n + 2),  mish'(x) = t + x sigmoid(x) (1 - t^2) with t = n / (n + 2);
// for x > 20, mish(x) = x to float precision.
namespace {
template <class T>
void mish_kernel(const T* x, T* y, T* dy_scale, const T* g, int64_t n) {
  // Tiles of fixed-capacity arrays on the stack: no heap allocation per call. The tile is a
  // multiple of every SIMD packet, so the values equal those of one whole-range expression.
  constexpr int kTile = 256;
  using Array = Eigen::Array<T, Eigen::Dynamic, 1, 0, kTile, 1>;
  using Map = Eigen::Map<const Eigen::Array<T, Eigen::Dynamic, 1>>;
  using MutableMap = Eigen::Map<Eigen::Array<T, Eigen::Dynamic, 1>>;
  parallel_for(n, kElementwiseGrain, [&](int64_t begin, int64_t end) {
    for (int64_t at = begin; at < end; at += kTile) {
      const int64_t len = std::min<int64_t>(kTile, end - at);
      Map X(x + at, len);
      const Array e = X.min(T(20)).exp();
      const auto big = X > T(20);
      if (y) {
        // One pass after the exp: tanh(softplus(x)) = q / (q + 2) with q = e (e + 2).
        const auto q = e * (e + T(2));
        MutableMap(y + at, len) = big.select(X, X * q / (q + T(2)));
      }
      if (dy_scale) {
        const Array q = e * (e + T(2));
        const Array t = q / (q + T(2));
        const Array sig = e / (e + T(1));
        const Array d = big.select(Array::Ones(len), t + X * sig * (T(1) - t * t));
        MutableMap(dy_scale + at, len) = d * Map(g + at, len);
      }
    }
  });
}
}  // namespace

Tensor mish(const Tensor& a) {
  Tensor out = Tensor::empty(a.shape(), a.dtype());
  dispatch_dtype(a.dtype(), [&]<class T>() {
    mish_kernel<T>(a.data<T>(), out.data<T>(), nullptr, nullptr, a.numel());
  });
  if (needs_grad(a)) {
    record(
        out, {a},
        [a](const Tensor& g) -> Grads {
          Tensor gin = Tensor::empty(g.shape(), g.dtype());
          dispatch_dtype(g.dtype(), [&]<class T>() {
            mish_kernel<T>(a.data<T>(), nullptr, gin.data<T>(), g.data<T>(), g.numel());
          });
          return {gin};
        },
        "mish");
  }
  return out;
}

}  // namespace efflow
