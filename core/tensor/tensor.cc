#include "efflow/tensor/tensor.h"

#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <map>
#include <mutex>
#include <new>
#include <sstream>

#include "efflow/tensor/tensor_impl.h"

namespace efflow {

const char* dtype_name(DType dtype) { return dtype == DType::kFloat32 ? "float32" : "float64"; }
size_t dtype_size(DType dtype) { return dtype == DType::kFloat32 ? 4 : 8; }

std::string shape_string(const Shape& shape) {
  std::ostringstream out;
  out << "[";
  for (size_t i = 0; i < shape.size(); ++i) out << (i ? ", " : "") << shape[i];
  out << "]";
  return out.str();
}

int64_t shape_numel(const Shape& shape) {
  int64_t n = 1;
  for (int64_t d : shape) n *= d;
  return n;
}

int64_t normalize_axis(int64_t axis, int64_t dims, const char* op) {
  int64_t a = axis < 0 ? axis + dims : axis;
  EFFLOW_CHECK(a >= 0 && a < dims)
      << op << ": axis " << axis << " out of range for " << dims << " dimensions";
  return a;
}

void check_same_dtype(const Tensor& a, const Tensor& b, const char* op) {
  EFFLOW_CHECK(a.dtype() == b.dtype()) << op << ": dtypes differ (" << dtype_name(a.dtype())
                                       << " vs " << dtype_name(b.dtype()) << ")";
}

// ------------------------------------------------------------------ storage with a block cache
namespace {

// Freed blocks are kept per size (rounded to 64 bytes) up to a total budget; a repeated
// inference with the same shapes then never calls the system allocator.
class BlockCache {
 public:
  static BlockCache& instance() {
    static BlockCache* cache = new BlockCache();  // never destroyed: outlives static tensors
    return *cache;
  }
  void* take(size_t bytes) {
    {
      std::lock_guard<std::mutex> lock(mutex_);
      auto it = free_.find(bytes);
      if (it != free_.end() && !it->second.empty()) {
        void* p = it->second.back();
        it->second.pop_back();
        cached_bytes_ -= bytes;
        return p;
      }
    }
    void* p = std::aligned_alloc(64, bytes);
    // std::bad_alloc, as from new: the config layer reports it at the block whose sizes asked
    // for it (a width of 1e11 is bad input, not a bug).
    if (p == nullptr) throw std::bad_alloc();
    return p;
  }
  void give(void* p, size_t bytes) {
    {
      std::lock_guard<std::mutex> lock(mutex_);
      if (cached_bytes_ + bytes <= kBudgetBytes) {
        free_[bytes].push_back(p);
        cached_bytes_ += bytes;
        return;
      }
    }
    std::free(p);
  }

 private:
  static constexpr size_t kBudgetBytes = size_t{1} << 30;
  std::mutex mutex_;
  std::map<size_t, std::vector<void*>> free_;
  size_t cached_bytes_ = 0;
};

size_t rounded_bytes(size_t bytes) { return ((bytes + 63) / 64) * 64 + (bytes == 0 ? 64 : 0); }

std::shared_ptr<TensorImpl> make_impl(const Shape& shape, DType dtype) {
  EFFLOW_CHECK(shape.size() <= static_cast<size_t>(kMaxDims))
      << "tensors have at most " << kMaxDims << " dimensions, got " << shape_string(shape);
  for (int64_t d : shape) EFFLOW_CHECK(d >= 0) << "negative dimension in " << shape_string(shape);
  auto impl = std::allocate_shared<TensorImpl>(PoolAllocator<TensorImpl>());
  impl->shape = shape;
  impl->dtype = dtype;
  impl->numel = shape_numel(shape);
  impl->storage = std::allocate_shared<Storage>(
      PoolAllocator<Storage>(), static_cast<size_t>(impl->numel) * dtype_size(dtype));
  return impl;
}

}  // namespace

Storage::Storage(size_t requested) : bytes(rounded_bytes(requested)) {
  data = BlockCache::instance().take(bytes);
}
Storage::~Storage() { BlockCache::instance().give(data, bytes); }

// ------------------------------------------------------------------ creation
Tensor Tensor::empty(const Shape& shape, DType dtype) { return Tensor(make_impl(shape, dtype)); }

Tensor Tensor::zeros(const Shape& shape, DType dtype) {
  Tensor t = empty(shape, dtype);
  std::memset(t.impl_->storage->data, 0, t.numel() * dtype_size(dtype));
  return t;
}

Tensor Tensor::ones(const Shape& shape, DType dtype) { return full(shape, 1.0, dtype); }

Tensor Tensor::full(const Shape& shape, double value, DType dtype) {
  Tensor t = empty(shape, dtype);
  t.fill_(value);
  return t;
}

Tensor Tensor::scalar(double value, DType dtype) { return full({}, value, dtype); }

Tensor Tensor::from_vector(const Shape& shape, std::span<const float> values) {
  EFFLOW_CHECK(static_cast<int64_t>(values.size()) == shape_numel(shape))
      << "from_vector: " << values.size() << " values for shape " << shape_string(shape);
  Tensor t = empty(shape, DType::kFloat32);
  std::memcpy(t.data<float>(), values.data(), values.size() * sizeof(float));
  return t;
}

Tensor Tensor::from_vector(const Shape& shape, std::span<const double> values) {
  EFFLOW_CHECK(static_cast<int64_t>(values.size()) == shape_numel(shape))
      << "from_vector: " << values.size() << " values for shape " << shape_string(shape);
  Tensor t = empty(shape, DType::kFloat64);
  std::memcpy(t.data<double>(), values.data(), values.size() * sizeof(double));
  return t;
}

Tensor Tensor::from_vector(const Shape& shape, std::initializer_list<double> values, DType dtype) {
  EFFLOW_CHECK(static_cast<int64_t>(values.size()) == shape_numel(shape))
      << "from_vector: " << values.size() << " values for shape " << shape_string(shape);
  Tensor t = empty(shape, dtype);
  dispatch_dtype(dtype, [&]<class T>() {
    T* d = t.data<T>();
    for (double v : values) *d++ = static_cast<T>(v);
  });
  return t;
}

Tensor Tensor::arange(int64_t n, DType dtype) {
  Tensor t = empty({n}, dtype);
  dispatch_dtype(dtype, [&]<class T>() {
    T* d = t.data<T>();
    for (int64_t i = 0; i < n; ++i) d[i] = static_cast<T>(i);
  });
  return t;
}

Tensor Tensor::randn(const Shape& shape, Rng& rng, DType dtype) {
  Tensor t = empty(shape, dtype);
  dispatch_dtype(dtype, [&]<class T>() {
    T* d = t.data<T>();
    for (int64_t i = 0; i < t.numel(); ++i) d[i] = static_cast<T>(rng.normal());
  });
  return t;
}

Tensor Tensor::rand(const Shape& shape, Rng& rng, DType dtype) {
  return uniform(shape, 0.0, 1.0, rng, dtype);
}

Tensor Tensor::uniform(const Shape& shape, double low, double high, Rng& rng, DType dtype) {
  Tensor t = empty(shape, dtype);
  dispatch_dtype(dtype, [&]<class T>() {
    T* d = t.data<T>();
    for (int64_t i = 0; i < t.numel(); ++i)
      d[i] = static_cast<T>(low + (high - low) * rng.uniform());
  });
  return t;
}

// ------------------------------------------------------------------ metadata and access
const Shape& Tensor::shape() const {
  EFFLOW_CHECK(impl_) << "shape() of an undefined tensor";
  return impl_->shape;
}
int64_t Tensor::dim() const { return static_cast<int64_t>(shape().size()); }
int64_t Tensor::size(int64_t axis) const { return shape()[normalize_axis(axis, dim(), "size")]; }
int64_t Tensor::numel() const {
  EFFLOW_CHECK(impl_) << "numel() of an undefined tensor";
  return impl_->numel;
}
DType Tensor::dtype() const {
  EFFLOW_CHECK(impl_) << "dtype() of an undefined tensor";
  return impl_->dtype;
}

template <class T>
T* Tensor::data() {
  EFFLOW_CHECK(impl_) << "data() of an undefined tensor";
  EFFLOW_CHECK(impl_->dtype == dtype_of<T>()) << "data<" << dtype_name(dtype_of<T>()) << ">() of a "
                                              << dtype_name(impl_->dtype) << " tensor";
  return static_cast<T*>(impl_->storage->data);
}
template <class T>
const T* Tensor::data() const {
  return const_cast<Tensor*>(this)->data<T>();
}
template EFFLOW_EXPORT float* Tensor::data<float>();
template EFFLOW_EXPORT double* Tensor::data<double>();
template EFFLOW_EXPORT const float* Tensor::data<float>() const;
template EFFLOW_EXPORT const double* Tensor::data<double>() const;

double Tensor::item() const {
  EFFLOW_CHECK(numel() == 1) << "item() of a tensor with shape " << shape_string(shape());
  return dispatch_dtype(dtype(), [&]<class T>() { return static_cast<double>(data<T>()[0]); });
}

std::vector<double> Tensor::to_vector() const {
  std::vector<double> out(numel());
  dispatch_dtype(dtype(), [&]<class T>() {
    const T* d = data<T>();
    for (int64_t i = 0; i < numel(); ++i) out[i] = d[i];
  });
  return out;
}

std::string Tensor::to_string(int max_values) const {
  if (!defined()) return "Tensor(undefined)";
  std::ostringstream out;
  out << "Tensor(" << shape_string(shape()) << ", " << dtype_name(dtype()) << ", [";
  std::vector<double> v = to_vector();
  for (int64_t i = 0; i < numel() && i < max_values; ++i) out << (i ? ", " : "") << v[i];
  if (numel() > max_values) out << ", ...";
  out << "])";
  return out.str();
}

Tensor& Tensor::copy_(const Tensor& source) {
  EFFLOW_CHECK(shape() == source.shape() && dtype() == source.dtype())
      << "copy_: " << shape_string(source.shape()) << " " << dtype_name(source.dtype()) << " into "
      << shape_string(shape()) << " " << dtype_name(dtype());
  if (impl_->storage != source.impl_->storage) {
    std::memcpy(impl_->storage->data, source.impl_->storage->data, numel() * dtype_size(dtype()));
  }
  return *this;
}

Tensor& Tensor::fill_(double value) {
  dispatch_dtype(dtype(), [&]<class T>() {
    T* d = data<T>();
    std::fill(d, d + numel(), static_cast<T>(value));
  });
  return *this;
}

Tensor Tensor::view_as_shape(const Shape& new_shape) const {
  EFFLOW_CHECK(shape_numel(new_shape) == numel())
      << "view_as_shape: " << shape_string(shape()) << " -> " << shape_string(new_shape);
  auto impl = std::allocate_shared<TensorImpl>(PoolAllocator<TensorImpl>());
  impl->shape = new_shape;
  impl->dtype = impl_->dtype;
  impl->numel = impl_->numel;
  impl->storage = impl_->storage;
  return Tensor(impl);
}

bool Tensor::shares_storage_with(const Tensor& other) const {
  return defined() && other.defined() && impl_->storage == other.impl_->storage;
}

// ------------------------------------------------------------------ conversion and autodiff
Tensor Tensor::to(DType target) const {
  if (target == dtype()) return *this;
  Tensor out = empty(shape(), target);
  dispatch_dtype(dtype(), [&]<class S>() {
    dispatch_dtype(target, [&]<class D>() {
      const S* s = data<S>();
      D* d = out.data<D>();
      for (int64_t i = 0; i < numel(); ++i) d[i] = static_cast<D>(s[i]);
    });
  });
  if (needs_grad(*this)) {
    DType source_dtype = dtype();
    record(
        out, {*this}, [source_dtype](const Tensor& g) -> Grads { return {g.to(source_dtype)}; },
        "to");
  }
  return out;
}

Tensor Tensor::clone() const {
  Tensor out = empty(shape(), dtype());
  std::memcpy(out.impl_->storage->data, impl_->storage->data, numel() * dtype_size(dtype()));
  if (needs_grad(*this)) {
    record(
        out, {*this}, [](const Tensor& g) -> Grads { return {g}; }, "clone");
  }
  return out;
}

Tensor Tensor::detach() const { return view_as_shape(shape()); }

bool Tensor::requires_grad() const { return impl_ && impl_->requires_grad; }

Tensor& Tensor::set_requires_grad(bool value) {
  EFFLOW_CHECK(impl_ && !impl_->grad_fn) << "set_requires_grad: only defined leaf tensors";
  impl_->requires_grad = value;
  return *this;
}

bool Tensor::is_leaf() const { return !impl_->grad_fn; }

Tensor Tensor::grad() const { return impl_->grad ? Tensor(impl_->grad) : Tensor(); }

void Tensor::set_grad(const Tensor& grad) {
  EFFLOW_CHECK(!grad.defined() || grad.shape() == shape())
      << "set_grad: gradient shape " << shape_string(grad.shape()) << " for tensor "
      << shape_string(shape());
  impl_->grad = grad.impl_ptr();
}

void Tensor::zero_grad() { impl_->grad.reset(); }

// ------------------------------------------------------------------ Rng: xoshiro256**
namespace {
uint64_t splitmix64(uint64_t& x) {
  uint64_t z = (x += 0x9e3779b97f4a7c15ULL);
  z = (z ^ (z >> 30)) * 0xbf58476d1ce4e5b9ULL;
  z = (z ^ (z >> 27)) * 0x94d049bb133111ebULL;
  return z ^ (z >> 31);
}
uint64_t rotl(uint64_t x, int k) { return (x << k) | (x >> (64 - k)); }
}  // namespace

Rng::Rng(uint64_t seed) {
  uint64_t x = seed;
  for (uint64_t& s : state_) s = splitmix64(x);
}

uint64_t Rng::next_u64() {
  const uint64_t result = rotl(state_[1] * 5, 7) * 9;
  const uint64_t t = state_[1] << 17;
  state_[2] ^= state_[0];
  state_[3] ^= state_[1];
  state_[1] ^= state_[2];
  state_[0] ^= state_[3];
  state_[2] ^= t;
  state_[3] = rotl(state_[3], 45);
  return result;
}

double Rng::uniform() { return static_cast<double>(next_u64() >> 11) * 0x1.0p-53; }

double Rng::normal() {
  if (has_spare_normal_) {
    has_spare_normal_ = false;
    return spare_normal_;
  }
  // Marsaglia's polar method: exact, no trigonometry.
  double u, v, s;
  do {
    u = 2.0 * uniform() - 1.0;
    v = 2.0 * uniform() - 1.0;
    s = u * u + v * v;
  } while (s >= 1.0 || s == 0.0);
  const double f = std::sqrt(-2.0 * std::log(s) / s);
  spare_normal_ = v * f;
  has_spare_normal_ = true;
  return u * f;
}

int64_t Rng::uniform_int(int64_t low, int64_t high_exclusive) {
  EFFLOW_CHECK(high_exclusive > low) << "uniform_int: empty range";
  const uint64_t span = static_cast<uint64_t>(high_exclusive - low);
  // Rejection sampling to avoid modulo bias.
  const uint64_t limit = UINT64_MAX - UINT64_MAX % span;
  uint64_t x;
  do x = next_u64();
  while (x >= limit);
  return low + static_cast<int64_t>(x % span);
}

Rng Rng::fork() { return Rng(next_u64()); }

std::string Rng::state() const {
  // Four state words, the spare-normal flag and the spare's bits, as hexadecimal words.
  uint64_t spare_bits;
  std::memcpy(&spare_bits, &spare_normal_, sizeof spare_bits);
  char text[6 * 17 + 1];
  std::snprintf(
      text, sizeof text, "%016llx %016llx %016llx %016llx %016llx %016llx",
      static_cast<unsigned long long>(state_[0]), static_cast<unsigned long long>(state_[1]),
      static_cast<unsigned long long>(state_[2]), static_cast<unsigned long long>(state_[3]),
      static_cast<unsigned long long>(has_spare_normal_ ? 1 : 0),
      static_cast<unsigned long long>(spare_bits));
  return text;
}

void Rng::set_state(const std::string& text) {
  unsigned long long w[6];
  EFFLOW_CHECK(std::sscanf(text.c_str(), "%llx %llx %llx %llx %llx %llx", &w[0], &w[1], &w[2],
                           &w[3], &w[4], &w[5]) == 6)
      << "Rng::set_state: not a generator state: '" << text << "'";
  for (int i = 0; i < 4; ++i) state_[i] = w[i];
  has_spare_normal_ = w[4] != 0;
  const uint64_t spare_bits = w[5];
  std::memcpy(&spare_normal_, &spare_bits, sizeof spare_bits);
}

}  // namespace efflow
