// Shape ops. Tensors are contiguous, so reshape-like ops share storage and the others copy
// with one strided loop.
#include <cstring>
#include <numeric>

#include "efflow/tensor/elementwise.h"
#include "efflow/tensor/ops.h"

namespace efflow {
namespace {

Shape contiguous_strides(const Shape& shape) {
  Shape s(shape.size());
  int64_t stride = 1;
  for (int64_t i = static_cast<int64_t>(shape.size()) - 1; i >= 0; --i) {
    s[i] = stride;
    stride *= shape[i];
  }
  return s;
}

// out[index] = in[sum index_d * in_strides[d]] over the output shape (no autodiff).
Tensor strided_copy(const Tensor& in, const Shape& out_shape, const Shape& strides) {
  Tensor out = Tensor::empty(out_shape, in.dtype());
  if (out.numel() == 0) return out;
  const int64_t dims = static_cast<int64_t>(out_shape.size());
  if (dims == 0) return in.clone().detach();
  const int64_t inner = out_shape[dims - 1];
  const int64_t inner_stride = strides[dims - 1];
  const int64_t outer = out.numel() / inner;
  dispatch_dtype(in.dtype(), [&]<class T>() {
    const T* x = in.data<T>();
    T* y = out.data<T>();
    parallel_for(outer, std::max<int64_t>(1, kElementwiseGrain / std::max<int64_t>(inner, 1)),
                 [&](int64_t begin, int64_t end) {
                   for (int64_t o = begin; o < end; ++o) {
                     int64_t rem = o, off = 0;
                     for (int64_t d = dims - 2; d >= 0; --d) {
                       off += (rem % out_shape[d]) * strides[d];
                       rem /= out_shape[d];
                     }
                     const T* src = x + off;
                     T* dst = y + o * inner;
                     if (inner_stride == 1) {
                       std::memcpy(dst, src, inner * sizeof(T));
                     } else {
                       for (int64_t i = 0; i < inner; ++i) dst[i] = src[i * inner_stride];
                     }
                   }
                 });
  });
  return out;
}

}  // namespace

Tensor reshape(const Tensor& a, const Shape& shape_in) {
  Shape shape = shape_in;
  int64_t known = 1, infer = -1;
  for (size_t i = 0; i < shape.size(); ++i) {
    if (shape[i] == -1) {
      EFFLOW_CHECK(infer < 0) << "reshape: more than one -1 in " << shape_string(shape_in);
      infer = static_cast<int64_t>(i);
    } else {
      known *= shape[i];
    }
  }
  if (infer >= 0) {
    EFFLOW_CHECK(known > 0 && a.numel() % known == 0)
        << "reshape: cannot infer -1 in " << shape_string(shape_in) << " for "
        << shape_string(a.shape());
    shape[infer] = a.numel() / known;
  }
  EFFLOW_CHECK(shape_numel(shape) == a.numel())
      << "reshape: " << shape_string(a.shape()) << " -> " << shape_string(shape_in);
  Tensor out = a.view_as_shape(shape);
  if (needs_grad(a)) {
    record(
        out, {a}, [original = a.shape()](const Tensor& g) { return Grads{reshape(g, original)}; },
        "reshape");
  }
  return out;
}

Tensor flatten(const Tensor& a, int64_t start_in, int64_t end_in) {
  if (a.dim() == 0) return reshape(a, {1});
  const int64_t start = normalize_axis(start_in, a.dim(), "flatten");
  const int64_t end = normalize_axis(end_in, a.dim(), "flatten");
  Shape shape;
  for (int64_t i = 0; i < start; ++i) shape.push_back(a.size(i));
  int64_t merged = 1;
  for (int64_t i = start; i <= end; ++i) merged *= a.size(i);
  shape.push_back(merged);
  for (int64_t i = end + 1; i < a.dim(); ++i) shape.push_back(a.size(i));
  return reshape(a, shape);
}

Tensor unsqueeze(const Tensor& a, int64_t axis_in) {
  const int64_t axis = normalize_axis(axis_in, a.dim() + 1, "unsqueeze");
  Shape shape = a.shape();
  shape.insert(shape.begin() + axis, 1);
  return reshape(a, shape);
}

Tensor squeeze(const Tensor& a, int64_t axis_in) {
  const int64_t axis = normalize_axis(axis_in, a.dim(), "squeeze");
  EFFLOW_CHECK(a.size(axis) == 1) << "squeeze: axis " << axis << " has size " << a.size(axis);
  Shape shape = a.shape();
  shape.erase(shape.begin() + axis);
  return reshape(a, shape);
}

Tensor permute(const Tensor& a, const Shape& order_in) {
  EFFLOW_CHECK(static_cast<int64_t>(order_in.size()) == a.dim())
      << "permute: " << order_in.size() << " axes for " << a.dim() << " dimensions";
  Shape order;
  bool seen[kMaxDims] = {};
  for (int64_t o : order_in) {
    const int64_t axis = normalize_axis(o, a.dim(), "permute");
    EFFLOW_CHECK(!seen[axis]) << "permute: axis " << axis << " repeated";
    seen[axis] = true;
    order.push_back(axis);
  }
  const Shape in_strides = contiguous_strides(a.shape());
  Shape out_shape(a.dim());
  Shape strides(a.dim());
  for (int64_t i = 0; i < a.dim(); ++i) {
    out_shape[i] = a.size(order[i]);
    strides[i] = in_strides[order[i]];
  }
  Tensor out = strided_copy(a, out_shape, strides);
  if (needs_grad(a)) {
    Shape inverse(order.size());
    for (size_t i = 0; i < order.size(); ++i) inverse[order[i]] = static_cast<int64_t>(i);
    record(
        out, {a}, [inverse](const Tensor& g) { return Grads{permute(g, inverse)}; }, "permute");
  }
  return out;
}

Tensor transpose(const Tensor& a, int64_t axis0, int64_t axis1) {
  Shape order(a.dim());
  std::iota(order.begin(), order.end(), 0);
  std::swap(order[normalize_axis(axis0, a.dim(), "transpose")],
            order[normalize_axis(axis1, a.dim(), "transpose")]);
  return permute(a, order);
}

Tensor slice(const Tensor& a, int64_t axis_in, int64_t start, int64_t end, int64_t step) {
  const int64_t axis = normalize_axis(axis_in, a.dim(), "slice");
  const int64_t n = a.size(axis);
  EFFLOW_CHECK(step >= 1) << "slice: step must be positive, got " << step;
  if (start < 0) start += n;
  if (end < 0) end += n;
  end = std::min(end, n);
  EFFLOW_CHECK(start >= 0 && start <= end)
      << "slice: [" << start << ", " << end << ") out of range for size " << n;
  const int64_t count = (end - start + step - 1) / step;
  Shape out_shape = a.shape();
  out_shape[axis] = count;
  Tensor out = Tensor::empty(out_shape, a.dtype());
  if (out.numel() > 0) {
    const AxisView v = axis_view(a.shape(), axis);
    dispatch_dtype(a.dtype(), [&]<class T>() {
      const T* x = a.data<T>() + start * v.inner;
      T* y = out.data<T>();
      for (int64_t o = 0; o < v.outer; ++o) {
        for (int64_t j = 0; j < count; ++j) {
          std::memcpy(y + (o * count + j) * v.inner, x + (o * v.n + j * step) * v.inner,
                      v.inner * sizeof(T));
        }
      }
    });
  }
  if (needs_grad(a)) {
    record(
        out, {a},
        [shape = a.shape(), axis, start, step, count](const Tensor& g) {
          Tensor gin = Tensor::zeros(shape, g.dtype());
          const AxisView v = axis_view(shape, axis);
          dispatch_dtype(g.dtype(), [&]<class T>() {
            const T* gp = g.data<T>();
            T* gi = gin.data<T>() + start * v.inner;
            for (int64_t o = 0; o < v.outer; ++o) {
              for (int64_t j = 0; j < count; ++j) {
                std::memcpy(gi + (o * v.n + j * step) * v.inner, gp + (o * count + j) * v.inner,
                            v.inner * sizeof(T));
              }
            }
          });
          return Grads{gin};
        },
        "slice");
  }
  return out;
}

Tensor concat(std::span<const Tensor> parts, int64_t axis_in) {
  EFFLOW_CHECK(!parts.empty()) << "concat: no tensors";
  const Tensor& first = parts[0];
  const int64_t axis = normalize_axis(axis_in, first.dim(), "concat");
  Shape out_shape = first.shape();
  int64_t total = 0;
  for (const Tensor& p : parts) {
    check_same_dtype(first, p, "concat");
    EFFLOW_CHECK(p.dim() == first.dim()) << "concat: ranks differ";
    for (int64_t d = 0; d < first.dim(); ++d) {
      EFFLOW_CHECK(d == axis || p.size(d) == first.size(d))
          << "concat: shapes " << shape_string(first.shape()) << " and " << shape_string(p.shape())
          << " differ outside axis " << axis;
    }
    total += p.size(axis);
  }
  out_shape[axis] = total;
  Tensor out = Tensor::empty(out_shape, first.dtype());
  const AxisView v = axis_view(out_shape, axis);
  dispatch_dtype(first.dtype(), [&]<class T>() {
    T* y = out.data<T>();
    int64_t offset = 0;
    for (const Tensor& p : parts) {
      const int64_t n = p.size(axis);
      const T* x = p.data<T>();
      for (int64_t o = 0; o < v.outer; ++o) {
        std::memcpy(y + (o * total + offset) * v.inner, x + o * n * v.inner,
                    n * v.inner * sizeof(T));
      }
      offset += n;
    }
  });
  if (needs_grad(parts)) {
    std::vector<int64_t> sizes;
    for (const Tensor& p : parts) sizes.push_back(p.size(axis));
    record(
        out, std::vector<Tensor>(parts.begin(), parts.end()),
        [axis, sizes](const Tensor& g) {
          Grads grads;
          int64_t offset = 0;
          for (int64_t n : sizes) {
            grads.push_back(slice(g, axis, offset, offset + n));
            offset += n;
          }
          return grads;
        },
        "concat");
  }
  return out;
}

Tensor stack(const std::vector<Tensor>& parts, int64_t axis_in) {
  EFFLOW_CHECK(!parts.empty()) << "stack: no tensors";
  const int64_t axis = normalize_axis(axis_in, parts[0].dim() + 1, "stack");
  std::vector<Tensor> expanded;
  for (const Tensor& p : parts) {
    EFFLOW_CHECK(p.shape() == parts[0].shape())
        << "stack: shapes " << shape_string(parts[0].shape()) << " and " << shape_string(p.shape())
        << " differ";
    expanded.push_back(unsqueeze(p, axis));
  }
  return concat(expanded, axis);
}

Tensor expand(const Tensor& a, const Shape& shape) {
  if (a.shape() == shape) return a;
  const Shape check = broadcast_shapes(a.shape(), shape, "expand");
  EFFLOW_CHECK(check == shape) << "expand: " << shape_string(a.shape()) << " -> "
                               << shape_string(shape);
  Shape strides(shape.size());
  broadcast_strides(a.shape(), shape, strides.data());
  Tensor out = strided_copy(a, shape, strides);
  if (needs_grad(a)) {
    record(
        out, {a},
        [original = a.shape()](const Tensor& g) { return Grads{sum_to_shape(g, original)}; },
        "expand");
  }
  return out;
}

Tensor index_select(const Tensor& a, int64_t axis_in, const std::vector<int64_t>& indices) {
  const int64_t axis = normalize_axis(axis_in, a.dim(), "index_select");
  const AxisView v = axis_view(a.shape(), axis);
  for (int64_t i : indices) {
    EFFLOW_CHECK(i >= 0 && i < v.n)
        << "index_select: index " << i << " out of range for size " << v.n;
  }
  const int64_t count = static_cast<int64_t>(indices.size());
  Shape out_shape = a.shape();
  out_shape[axis] = count;
  Tensor out = Tensor::empty(out_shape, a.dtype());
  dispatch_dtype(a.dtype(), [&]<class T>() {
    const T* x = a.data<T>();
    T* y = out.data<T>();
    for (int64_t o = 0; o < v.outer; ++o) {
      for (int64_t j = 0; j < count; ++j) {
        std::memcpy(y + (o * count + j) * v.inner, x + (o * v.n + indices[j]) * v.inner,
                    v.inner * sizeof(T));
      }
    }
  });
  if (needs_grad(a)) {
    record(
        out, {a},
        [shape = a.shape(), axis, indices](const Tensor& g) {
          Tensor gin = Tensor::zeros(shape, g.dtype());
          const AxisView v = axis_view(shape, axis);
          const int64_t count = static_cast<int64_t>(indices.size());
          dispatch_dtype(g.dtype(), [&]<class T>() {
            const T* gp = g.data<T>();
            T* gi = gin.data<T>();
            for (int64_t o = 0; o < v.outer; ++o) {
              for (int64_t j = 0; j < count; ++j) {
                T* dst = gi + (o * v.n + indices[j]) * v.inner;
                const T* src = gp + (o * count + j) * v.inner;
                for (int64_t i = 0; i < v.inner; ++i) dst[i] += src[i];
              }
            }
          });
          return Grads{gin};
        },
        "index_select");
  }
  return out;
}

Tensor gather(const Tensor& a, int64_t axis_in, const std::vector<int64_t>& index,
              const Shape& index_shape) {
  const int64_t axis = normalize_axis(axis_in, a.dim(), "gather");
  EFFLOW_CHECK(static_cast<int64_t>(index_shape.size()) == a.dim() &&
               shape_numel(index_shape) == static_cast<int64_t>(index.size()))
      << "gather: index shape " << shape_string(index_shape) << " for " << shape_string(a.shape());
  for (int64_t d = 0; d < a.dim(); ++d) {
    EFFLOW_CHECK(d == axis || index_shape[d] == a.size(d))
        << "gather: index shape " << shape_string(index_shape) << " does not match "
        << shape_string(a.shape()) << " outside axis " << axis;
  }
  const AxisView va = axis_view(a.shape(), axis);
  const AxisView vi = axis_view(index_shape, axis);
  for (int64_t i : index) {
    EFFLOW_CHECK(i >= 0 && i < va.n) << "gather: index " << i << " out of range for size " << va.n;
  }
  Tensor out = Tensor::empty(index_shape, a.dtype());
  dispatch_dtype(a.dtype(), [&]<class T>() {
    const T* x = a.data<T>();
    T* y = out.data<T>();
    for (int64_t o = 0; o < vi.outer; ++o)
      for (int64_t j = 0; j < vi.n; ++j)
        for (int64_t i = 0; i < vi.inner; ++i) {
          const int64_t k = (o * vi.n + j) * vi.inner + i;
          y[k] = x[(o * va.n + index[k]) * va.inner + i];
        }
  });
  if (needs_grad(a)) {
    record(
        out, {a},
        [shape = a.shape(), va, vi, index](const Tensor& g) {
          Tensor gin = Tensor::zeros(shape, g.dtype());
          dispatch_dtype(g.dtype(), [&]<class T>() {
            const T* gp = g.data<T>();
            T* gi = gin.data<T>();
            for (int64_t o = 0; o < vi.outer; ++o)
              for (int64_t j = 0; j < vi.n; ++j)
                for (int64_t i = 0; i < vi.inner; ++i) {
                  const int64_t k = (o * vi.n + j) * vi.inner + i;
                  gi[(o * va.n + index[k]) * va.inner + i] += gp[k];
                }
          });
          return Grads{gin};
        },
        "gather");
  }
  return out;
}

}  // namespace efflow
