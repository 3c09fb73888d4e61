// The engine's vectors: GCC's generic vectors of the widest width the target has (AVX-512,
// AVX or SSE), so that one source builds for each. Loads and stores go through memcpy, which
// compiles to unaligned vector moves.
#pragma once

#include <cstring>

namespace efflow::detail {

#if defined(__AVX512F__)
inline constexpr int kSimdBytes = 64;
inline constexpr int kSimdRegisters = 32;
#elif defined(__AVX__)
inline constexpr int kSimdBytes = 32;
inline constexpr int kSimdRegisters = 16;
#else
inline constexpr int kSimdBytes = 16;
inline constexpr int kSimdRegisters = 16;
#endif

template <class T>
struct Simd {
  typedef T Vec __attribute__((vector_size(kSimdBytes)));
  static constexpr int kLanes = kSimdBytes / static_cast<int>(sizeof(T));
  static Vec load(const T* p) {
    Vec v;
    std::memcpy(&v, p, sizeof(Vec));
    return v;
  }
  static void store(T* p, Vec v) { std::memcpy(p, &v, sizeof(Vec)); }
  static Vec splat(T x) { return Vec{} + x; }
  static T sum(Vec v) {
    T s = 0;
    for (int i = 0; i < kLanes; ++i) s += v[i];
    return s;
  }
};

}  // namespace efflow::detail
