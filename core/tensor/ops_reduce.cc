// Reductions and the softmax family. A reduction over one axis views the tensor as
// [outer, n, inner]; several axes are reduced one after another.
#include <algorithm>
#include <cmath>
#include <limits>

#include "efflow/tensor/elementwise.h"
#include "efflow/tensor/ops.h"

namespace efflow {
namespace {

// Sum over one axis, keeping it as size 1. No autodiff.
Tensor sum_axis_kernel(const Tensor& a, int64_t axis) {
  const AxisView v = axis_view(a.shape(), axis);
  Shape out_shape = a.shape();
  out_shape[axis] = 1;
  Tensor out = Tensor::zeros(out_shape, a.dtype());
  dispatch_dtype(a.dtype(), [&]<class T>() {
    const T* x = a.data<T>();
    T* y = out.data<T>();
    parallel_for(v.outer,
                 std::max<int64_t>(1, kElementwiseGrain / std::max<int64_t>(1, v.n * v.inner)),
                 [&](int64_t begin, int64_t end) {
                   for (int64_t o = begin; o < end; ++o) {
                     T* yo = y + o * v.inner;
                     const T* xo = x + o * v.n * v.inner;
                     if (v.inner == 1) {
                       T acc = 0;
                       for (int64_t j = 0; j < v.n; ++j) acc += xo[j];
                       yo[0] = acc;
                     } else {
                       for (int64_t j = 0; j < v.n; ++j) {
                         const T* row = xo + j * v.inner;
                         for (int64_t i = 0; i < v.inner; ++i) yo[i] += row[i];
                       }
                     }
                   }
                 });
  });
  return out;
}

std::vector<int64_t> normalized_axes(const std::vector<int64_t>& axes, int64_t dims,
                                     const char* op) {
  std::vector<int64_t> out;
  for (int64_t a : axes) out.push_back(normalize_axis(a, dims, op));
  std::sort(out.begin(), out.end());
  EFFLOW_CHECK(std::adjacent_find(out.begin(), out.end()) == out.end()) << op << ": repeated axis";
  return out;
}

Shape reduced_shape(const Shape& shape, const std::vector<int64_t>& axes, bool keepdim) {
  Shape out;
  for (int64_t i = 0; i < static_cast<int64_t>(shape.size()); ++i) {
    const bool reduced = std::binary_search(axes.begin(), axes.end(), i);
    if (!reduced) {
      out.push_back(shape[i]);
    } else if (keepdim) {
      out.push_back(1);
    }
  }
  return out;
}

}  // namespace

Tensor sum(const Tensor& a, const std::vector<int64_t>& axes_in, bool keepdim) {
  const std::vector<int64_t> axes = normalized_axes(axes_in, a.dim(), "sum");
  Tensor out = a.detach();
  for (int64_t axis : axes) out = sum_axis_kernel(out, axis);
  out = out.view_as_shape(reduced_shape(a.shape(), axes, keepdim));
  if (needs_grad(a)) {
    record(
        out, {a},
        [shape = a.shape(), kept = reduced_shape(a.shape(), axes, true)](const Tensor& g) {
          return Grads{expand(reshape(g, kept), shape)};
        },
        "sum");
  }
  return out;
}

Tensor sum(const Tensor& a) {
  std::vector<int64_t> all(a.dim());
  for (int64_t i = 0; i < a.dim(); ++i) all[i] = i;
  if (all.empty()) return a.clone();
  // Flat accumulation in double: one pass, and accurate for large float tensors.
  double total = 0;
  dispatch_dtype(a.dtype(), [&]<class T>() {
    const T* x = a.data<T>();
    for (int64_t i = 0; i < a.numel(); ++i) total += x[i];
  });
  Tensor out = Tensor::scalar(total, a.dtype());
  if (needs_grad(a)) {
    record(
        out, {a}, [shape = a.shape()](const Tensor& g) { return Grads{expand(g, shape)}; }, "sum");
  }
  return out;
}

Tensor mean(const Tensor& a, const std::vector<int64_t>& axes, bool keepdim) {
  int64_t count = 1;
  for (int64_t axis : normalized_axes(axes, a.dim(), "mean")) count *= a.size(axis);
  return mul_scalar(sum(a, axes, keepdim), 1.0 / static_cast<double>(count));
}

Tensor mean(const Tensor& a) { return mul_scalar(sum(a), 1.0 / static_cast<double>(a.numel())); }

Tensor max(const Tensor& a, int64_t axis_in, bool keepdim) {
  const int64_t axis = normalize_axis(axis_in, a.dim(), "max");
  const AxisView v = axis_view(a.shape(), axis);
  EFFLOW_CHECK(v.n > 0) << "max over an empty axis";
  Shape kept = a.shape();
  kept[axis] = 1;
  Tensor out = Tensor::empty(kept, a.dtype());
  std::vector<int64_t> argmax(v.outer * v.inner);
  dispatch_dtype(a.dtype(), [&]<class T>() {
    const T* x = a.data<T>();
    T* y = out.data<T>();
    for (int64_t o = 0; o < v.outer; ++o) {
      for (int64_t i = 0; i < v.inner; ++i) {
        const T* p = x + o * v.n * v.inner + i;
        int64_t best = 0;
        for (int64_t j = 1; j < v.n; ++j) {
          if (p[j * v.inner] > p[best * v.inner]) best = j;
        }
        y[o * v.inner + i] = p[best * v.inner];
        argmax[o * v.inner + i] = best;
      }
    }
  });
  out = out.view_as_shape(reduced_shape(a.shape(), {axis}, keepdim));
  if (needs_grad(a)) {
    record(
        out, {a},
        [shape = a.shape(), v, argmax = std::move(argmax)](const Tensor& g) {
          Tensor gin = Tensor::zeros(shape, g.dtype());
          dispatch_dtype(g.dtype(), [&]<class T>() {
            const T* gp = g.data<T>();
            T* gi = gin.data<T>();
            for (int64_t o = 0; o < v.outer; ++o) {
              for (int64_t i = 0; i < v.inner; ++i) {
                const int64_t k = o * v.inner + i;
                gi[o * v.n * v.inner + argmax[k] * v.inner + i] = gp[k];
              }
            }
          });
          return Grads{gin};
        },
        "max");
  }
  return out;
}

namespace {

enum class SoftmaxKind { kSoftmax, kLogSoftmax };

// Numerically stable (log-)softmax along one axis; no autodiff.
Tensor softmax_kernel(const Tensor& a, int64_t axis, SoftmaxKind kind) {
  const AxisView v = axis_view(a.shape(), axis);
  Tensor out = Tensor::empty(a.shape(), a.dtype());
  dispatch_dtype(a.dtype(), [&]<class T>() {
    const T* x = a.data<T>();
    T* y = out.data<T>();
    for (int64_t o = 0; o < v.outer; ++o) {
      for (int64_t i = 0; i < v.inner; ++i) {
        const int64_t base = o * v.n * v.inner + i;
        T m = -std::numeric_limits<T>::infinity();
        for (int64_t j = 0; j < v.n; ++j) m = std::max(m, x[base + j * v.inner]);
        T s = 0;
        for (int64_t j = 0; j < v.n; ++j) s += std::exp(x[base + j * v.inner] - m);
        if (kind == SoftmaxKind::kSoftmax) {
          for (int64_t j = 0; j < v.n; ++j)
            y[base + j * v.inner] = std::exp(x[base + j * v.inner] - m) / s;
        } else {
          const T lse = m + std::log(s);
          for (int64_t j = 0; j < v.n; ++j) y[base + j * v.inner] = x[base + j * v.inner] - lse;
        }
      }
    }
  });
  return out;
}

}  // namespace

Tensor softmax(const Tensor& a, int64_t axis_in) {
  const int64_t axis = normalize_axis(axis_in, a.dim(), "softmax");
  Tensor out = softmax_kernel(a, axis, SoftmaxKind::kSoftmax);
  if (needs_grad(a)) {
    record(
        out, {a},
        [y = out.detach(), axis](const Tensor& g) {
          Tensor gy = mul(g, y);
          return Grads{sub(gy, mul(y, sum(gy, {axis}, true)))};
        },
        "softmax");
  }
  return out;
}

Tensor log_softmax(const Tensor& a, int64_t axis_in) {
  const int64_t axis = normalize_axis(axis_in, a.dim(), "log_softmax");
  Tensor out = softmax_kernel(a, axis, SoftmaxKind::kLogSoftmax);
  if (needs_grad(a)) {
    record(
        out, {a},
        [y = out.detach(), axis](const Tensor& g) {
          return Grads{sub(g, mul(exp(y), sum(g, {axis}, true)))};
        },
        "log_softmax");
  }
  return out;
}

Tensor logsumexp(const Tensor& a, int64_t axis_in, bool keepdim) {
  const int64_t axis = normalize_axis(axis_in, a.dim(), "logsumexp");
  Tensor m;
  {
    NoGradGuard no_grad;
    m = max(a, axis, true);
  }
  // m is a constant shift: the result and its gradient do not depend on it.
  Tensor shifted = sub(a, m);
  Tensor out = add(log(sum(exp(shifted), {axis}, true)), m);
  return keepdim ? out : squeeze(out, axis);
}

}  // namespace efflow
