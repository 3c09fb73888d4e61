// Elementwise loop templates shared by the kernel files of core/tensor (internal).
//   unary_map(a, f):     out[i] = f(a[i])
//   binary_map(a, b, f): out = f(a, b) with NumPy broadcasting
// f is a generic lambda, instantiated for float and double. Large loops run in parallel.
#pragma once

#include <algorithm>

#include "efflow/tensor/tensor_impl.h"
#include "efflow/tensor/threads.h"

namespace efflow {

inline constexpr int64_t kElementwiseGrain = 1 << 15;

EFFLOW_EXPORT Shape broadcast_shapes(const Shape& a, const Shape& b, const char* op);

template <class F>
Tensor unary_map(const Tensor& a, F f) {
  Tensor out = Tensor::empty(a.shape(), a.dtype());
  dispatch_dtype(a.dtype(), [&]<class T>() {
    const T* x = a.data<T>();
    T* y = out.data<T>();
    parallel_for(a.numel(), kElementwiseGrain, [&](int64_t begin, int64_t end) {
      for (int64_t i = begin; i < end; ++i) y[i] = f(x[i]);
    });
  });
  return out;
}

// Strides (in elements) of `shape` right-aligned into `dims` output dimensions, 0 where
// broadcast.
inline void broadcast_strides(const Shape& shape, const Shape& out, int64_t* strides) {
  const int64_t dims = static_cast<int64_t>(out.size());
  const int64_t offset = dims - static_cast<int64_t>(shape.size());
  int64_t stride = 1;
  for (int64_t i = dims - 1; i >= 0; --i) {
    const int64_t j = i - offset;
    if (j < 0 || shape[j] == 1) {
      strides[i] = 0;
    } else {
      strides[i] = stride;
    }
    if (j >= 0) stride *= shape[j];
  }
}

template <class F>
Tensor binary_map(const Tensor& a, const Tensor& b, F f, const char* op) {
  check_same_dtype(a, b, op);
  Tensor out;
  if (a.shape() == b.shape()) {
    out = Tensor::empty(a.shape(), a.dtype());
    dispatch_dtype(a.dtype(), [&]<class T>() {
      const T* x = a.data<T>();
      const T* z = b.data<T>();
      T* y = out.data<T>();
      parallel_for(a.numel(), kElementwiseGrain, [&](int64_t begin, int64_t end) {
        for (int64_t i = begin; i < end; ++i) y[i] = f(x[i], z[i]);
      });
    });
    return out;
  }
  const Shape shape = broadcast_shapes(a.shape(), b.shape(), op);
  out = Tensor::empty(shape, a.dtype());
  if (out.numel() == 0) return out;
  // Coalesce into [outer..., inner] where the inner dimension is the last one; iterate the
  // outer index with an odometer.
  const int64_t dims = static_cast<int64_t>(shape.size());
  int64_t sa[kMaxDims] = {}, sb[kMaxDims] = {};
  broadcast_strides(a.shape(), shape, sa);
  broadcast_strides(b.shape(), shape, sb);
  // Merge trailing dims while both operands are contiguous (or both broadcast) across them.
  int64_t inner = shape[dims - 1];
  int64_t inner_sa = sa[dims - 1], inner_sb = sb[dims - 1];
  int64_t outer_dims = dims - 1;
  while (outer_dims > 0) {
    const int64_t d = outer_dims - 1;
    const bool a_ok = (inner_sa == 0 && sa[d] == 0) || (inner_sa == 1 && sa[d] == inner);
    const bool b_ok = (inner_sb == 0 && sb[d] == 0) || (inner_sb == 1 && sb[d] == inner);
    if (!a_ok || !b_ok) break;
    inner *= shape[d];
    --outer_dims;
  }
  int64_t outer = 1;
  for (int64_t d = 0; d < outer_dims; ++d) outer *= shape[d];
  dispatch_dtype(a.dtype(), [&]<class T>() {
    const T* x = a.data<T>();
    const T* z = b.data<T>();
    T* y = out.data<T>();
    parallel_for(outer, std::max<int64_t>(1, kElementwiseGrain / std::max<int64_t>(inner, 1)),
                 [&](int64_t begin, int64_t end) {
                   // The outer index as an odometer: divided out once per chunk, then carried
                   // from row to row (the rows are short, 4 to 16 values for the UNet's FiLM,
                   // and two divisions per dimension and row had cost more than the row).
                   int64_t idx[kMaxDims] = {};
                   int64_t offa = 0, offb = 0;
                   for (int64_t d = outer_dims - 1, rem = begin; d >= 0; --d) {
                     idx[d] = rem % shape[d];
                     rem /= shape[d];
                     offa += idx[d] * sa[d];
                     offb += idx[d] * sb[d];
                   }
                   for (int64_t o = begin; o < end; ++o) {
                     const T* xa = x + offa;
                     const T* zb = z + offb;
                     T* yo = y + o * inner;
                     if (inner_sa == 1 && inner_sb == 1) {
                       for (int64_t i = 0; i < inner; ++i) yo[i] = f(xa[i], zb[i]);
                     } else if (inner_sa == 1) {
                       const T zv = zb[0];
                       for (int64_t i = 0; i < inner; ++i) yo[i] = f(xa[i], zv);
                     } else if (inner_sb == 1) {
                       const T xv = xa[0];
                       for (int64_t i = 0; i < inner; ++i) yo[i] = f(xv, zb[i]);
                     } else {
                       const T v = f(xa[0], zb[0]);
                       for (int64_t i = 0; i < inner; ++i) yo[i] = v;
                     }
                     for (int64_t d = outer_dims - 1; d >= 0; --d) {  // on to row o + 1
                       offa += sa[d];
                       offb += sb[d];
                       if (++idx[d] < shape[d]) break;
                       offa -= shape[d] * sa[d];
                       offb -= shape[d] * sb[d];
                       idx[d] = 0;
                     }
                   }
                 });
  });
  return out;
}

}  // namespace efflow
