// core/tensor: dense tensors, their kernels and reverse-mode autodiff. Depends on Eigen only.
//
// A Tensor is a cheap handle (shared_ptr) to a contiguous, row-major block of float32 or
// float64 values with up to 5 dimensions. Tensors are always contiguous: shape ops that cannot
// be expressed as a reinterpretation (permute, slice, ...) copy. That keeps every kernel a
// simple loop or GEMM and makes reshape and detach free.
//
// Autodiff follows flashlight's Variable: each op computes its result eagerly and, when grad
// mode is on and an input requires a gradient, attaches a node holding its inputs and a backward
// closure. Tensor::backward() sorts the graph iteratively and runs the closures in reverse.
#pragma once

#include <cstdint>
#include <initializer_list>
#include <memory>
#include <span>
#include <string>
#include <vector>

#include "efflow/base/error.h"
#include "efflow/tensor/block_pool.h"
#include "efflow_export.h"

namespace efflow {

enum class DType : uint8_t { kFloat32, kFloat64 };
EFFLOW_EXPORT const char* dtype_name(DType dtype);
EFFLOW_EXPORT size_t dtype_size(DType dtype);

// Sizes of each dimension. Its memory comes from the block pool (block_pool.h), as a tensor's
// handle and storage header do: an op that makes tensors of shapes seen before touches no
// system allocator.
using Shape = std::vector<int64_t, PoolAllocator<int64_t>>;
EFFLOW_EXPORT std::string shape_string(const Shape& shape);
EFFLOW_EXPORT int64_t shape_numel(const Shape& shape);
inline constexpr int kMaxDims = 5;

class Rng;
struct TensorImpl;
struct AutogradNode;

class EFFLOW_EXPORT Tensor {
 public:
  Tensor() = default;  // undefined tensor (no storage); defined() is false

  // --- creation ---
  static Tensor empty(const Shape& shape, DType dtype = DType::kFloat32);  // uninitialised
  static Tensor zeros(const Shape& shape, DType dtype = DType::kFloat32);
  static Tensor ones(const Shape& shape, DType dtype = DType::kFloat32);
  static Tensor full(const Shape& shape, double value, DType dtype = DType::kFloat32);
  static Tensor scalar(double value, DType dtype = DType::kFloat32);  // shape []
  static Tensor from_vector(const Shape& shape, std::span<const float> values);
  static Tensor from_vector(const Shape& shape, std::span<const double> values);
  static Tensor from_vector(const Shape& shape, std::initializer_list<double> values,
                            DType dtype = DType::kFloat32);
  static Tensor arange(int64_t n, DType dtype = DType::kFloat32);
  static Tensor randn(const Shape& shape, Rng& rng, DType dtype = DType::kFloat32);
  static Tensor rand(const Shape& shape, Rng& rng, DType dtype = DType::kFloat32);  // U[0,1)
  static Tensor uniform(const Shape& shape, double low, double high, Rng& rng,
                        DType dtype = DType::kFloat32);

  // --- metadata ---
  bool defined() const { return impl_ != nullptr; }
  const Shape& shape() const;
  int64_t dim() const;
  int64_t size(int64_t axis) const;  // negative axes count from the end
  int64_t numel() const;
  DType dtype() const;

  // --- data access (the dtype must match; checked) ---
  template <class T>
  T* data();
  template <class T>
  const T* data() const;
  double item() const;  // single-element tensors only
  std::vector<double> to_vector() const;
  std::string to_string(int max_values = 16) const;

  // --- conversion (differentiable unless noted) ---
  Tensor to(DType dtype) const;
  Tensor clone() const;
  Tensor detach() const;  // shares storage, no gradient history

  // --- autodiff ---
  bool requires_grad() const;
  Tensor& set_requires_grad(bool value = true);  // leaves only
  bool is_leaf() const;
  Tensor grad() const;  // undefined until a backward pass reaches this tensor
  void set_grad(const Tensor& grad);
  void zero_grad();  // drops the gradient (it becomes undefined)
  // Backpropagates from this tensor. Without a seed the tensor must have one element
  // (seed 1). The graph is freed as it is consumed.
  void backward() const;
  void backward(const Tensor& seed) const;

  // --- in-place, no autodiff (optimizers, initialisers, buffers) ---
  Tensor& copy_(const Tensor& source);  // same shape and dtype
  Tensor& fill_(double value);

  // Reinterprets the same storage with another shape (same numel). Not recorded by autodiff:
  // use reshape() in differentiable code.
  Tensor view_as_shape(const Shape& shape) const;
  bool shares_storage_with(const Tensor& other) const;

  TensorImpl* impl() const { return impl_.get(); }
  const std::shared_ptr<TensorImpl>& impl_ptr() const { return impl_; }
  explicit Tensor(std::shared_ptr<TensorImpl> impl) : impl_(std::move(impl)) {}

 private:
  std::shared_ptr<TensorImpl> impl_;
};

// Seeded random numbers; one generator per run, passed explicitly (same seed, same result).
class EFFLOW_EXPORT Rng {
 public:
  explicit Rng(uint64_t seed = 0);
  uint64_t next_u64();
  double uniform();  // [0, 1)
  double normal();   // N(0, 1)
  int64_t uniform_int(int64_t low, int64_t high_exclusive);
  Rng fork();  // an independent generator derived from this one's stream
  // The whole state as text (checkpoints: a resumed run draws the same numbers), and back.
  // InternalError for text that state() did not produce.
  std::string state() const;
  void set_state(const std::string& text);

 private:
  uint64_t state_[4];
  bool has_spare_normal_ = false;
  double spare_normal_ = 0.0;
};

}  // namespace efflow
