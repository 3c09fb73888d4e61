// Internals of Tensor shared by the kernel files of core/tensor. Not needed by users.
#pragma once

#include <memory>

#include "efflow/tensor/autograd.h"
#include "efflow/tensor/tensor.h"

namespace efflow {

// A block of 64-byte aligned memory. Freed blocks go back to a size-keyed cache so that
// repeated inference with the same shapes does not touch the system allocator.
struct EFFLOW_EXPORT Storage {
  explicit Storage(size_t bytes);
  ~Storage();
  Storage(const Storage&) = delete;
  Storage& operator=(const Storage&) = delete;
  void* data = nullptr;
  size_t bytes = 0;
};

struct TensorImpl {
  Shape shape;
  DType dtype = DType::kFloat32;
  std::shared_ptr<Storage> storage;
  int64_t numel = 0;
  bool requires_grad = false;
  std::shared_ptr<AutogradNode> grad_fn;  // null for leaves
  std::shared_ptr<TensorImpl> grad;
};

// Dispatches a generic lambda on the dtype: EFFLOW_DISPATCH(t.dtype(), [&]<class T>() {...}).
template <class F>
decltype(auto) dispatch_dtype(DType dtype, F&& f) {
  switch (dtype) {
    case DType::kFloat32:
      return f.template operator()<float>();
    case DType::kFloat64:
      return f.template operator()<double>();
  }
  throw InternalError("unknown dtype");
}

template <class T>
constexpr DType dtype_of();
template <>
constexpr DType dtype_of<float>() {
  return DType::kFloat32;
}
template <>
constexpr DType dtype_of<double>() {
  return DType::kFloat64;
}

// A tensor seen as [outer, n, inner] around one axis: what reductions, slices and concats
// iterate over.
struct AxisView {
  int64_t outer = 1, n = 1, inner = 1;
};
inline AxisView axis_view(const Shape& shape, int64_t axis) {
  AxisView v;
  for (int64_t i = 0; i < axis; ++i) v.outer *= shape[i];
  v.n = shape[axis];
  for (size_t i = axis + 1; i < shape.size(); ++i) v.inner *= shape[i];
  return v;
}

// Normalises a possibly negative axis against `dims`, with a clear message when out of range.
EFFLOW_EXPORT int64_t normalize_axis(int64_t axis, int64_t dims, const char* op);
// Checks that two tensors share a dtype; ops do not promote.
EFFLOW_EXPORT void check_same_dtype(const Tensor& a, const Tensor& b, const char* op);

}  // namespace efflow
