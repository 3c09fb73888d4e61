// Matrix transposes through register tiles (8 x 8 and 4 x 4 floats; other types and the edges
// one value at a time): the layout copies between [B, C, T] and the batch-innermost layout, and
// FiLM's embedding. GCC's generic vector shuffles, so any target compiles them.
#pragma once

#include <cstdint>
#include <cstring>
#include <type_traits>

namespace efflow::detail {

// An 8 x 8 float transpose in registers, dst[c][r] = src[r][c] + add, rows `src_stride` and
// `dst_stride` apart: the shuffles of the classic AVX sequence (unpack, shuffle, lane swap),
// written as generic vector shuffles so that any target compiles them.
inline void transpose8x8(const float* src, int64_t src_stride, float add, float* dst,
                         int64_t dst_stride) {
  typedef float V __attribute__((vector_size(32)));
  V r[8];
  for (int i = 0; i < 8; ++i) std::memcpy(&r[i], src + i * src_stride, sizeof(V));
  V t[8], u[8];
  for (int i = 0; i < 8; i += 2) {
    t[i] = __builtin_shufflevector(r[i], r[i + 1], 0, 8, 1, 9, 4, 12, 5, 13);
    t[i + 1] = __builtin_shufflevector(r[i], r[i + 1], 2, 10, 3, 11, 6, 14, 7, 15);
  }
  for (int i = 0; i < 8; i += 4) {
    u[i] = __builtin_shufflevector(t[i], t[i + 2], 0, 1, 8, 9, 4, 5, 12, 13);
    u[i + 1] = __builtin_shufflevector(t[i], t[i + 2], 2, 3, 10, 11, 6, 7, 14, 15);
    u[i + 2] = __builtin_shufflevector(t[i + 1], t[i + 3], 0, 1, 8, 9, 4, 5, 12, 13);
    u[i + 3] = __builtin_shufflevector(t[i + 1], t[i + 3], 2, 3, 10, 11, 6, 7, 14, 15);
  }
  for (int i = 0; i < 4; ++i) {
    const V lo = __builtin_shufflevector(u[i], u[i + 4], 0, 1, 2, 3, 8, 9, 10, 11) + add;
    const V hi = __builtin_shufflevector(u[i], u[i + 4], 4, 5, 6, 7, 12, 13, 14, 15) + add;
    std::memcpy(dst + i * dst_stride, &lo, sizeof(V));
    std::memcpy(dst + (i + 4) * dst_stride, &hi, sizeof(V));
  }
}

// The same for a 4 x 4 tile.
inline void transpose4x4(const float* src, int64_t src_stride, float add, float* dst,
                         int64_t dst_stride) {
  typedef float V __attribute__((vector_size(16)));
  V r[4];
  for (int i = 0; i < 4; ++i) std::memcpy(&r[i], src + i * src_stride, sizeof(V));
  const V t0 = __builtin_shufflevector(r[0], r[1], 0, 4, 1, 5);
  const V t1 = __builtin_shufflevector(r[0], r[1], 2, 6, 3, 7);
  const V t2 = __builtin_shufflevector(r[2], r[3], 0, 4, 1, 5);
  const V t3 = __builtin_shufflevector(r[2], r[3], 2, 6, 3, 7);
  const V out[4] = {__builtin_shufflevector(t0, t2, 0, 1, 4, 5) + add,
                    __builtin_shufflevector(t0, t2, 2, 3, 6, 7) + add,
                    __builtin_shufflevector(t1, t3, 0, 1, 4, 5) + add,
                    __builtin_shufflevector(t1, t3, 2, 3, 6, 7) + add};
  for (int i = 0; i < 4; ++i) std::memcpy(dst + i * dst_stride, &out[i], sizeof(V));
}

// dst[c][r] = src[r][c] + add for r < rows, c < cols. Floats go through 8 x 8 and 4 x 4 register
// tiles (the UNet's rows are 4, 8 or 16 long), the rest one value at a time.
template <class T>
void transpose_add(const T* src, int64_t src_stride, int64_t rows, int64_t cols, T add, T* dst,
                   int64_t dst_stride) {
  auto scalar = [&](int64_t r0, int64_t r1, int64_t c0, int64_t c1) {
    for (int64_t c = c0; c < c1; ++c) {
      for (int64_t r = r0; r < r1; ++r) dst[c * dst_stride + r] = src[r * src_stride + c] + add;
    }
  };
  int64_t r = 0;
  if constexpr (std::is_same_v<T, float>) {
    auto tile4 = [&](int64_t r0, int64_t c0) {
      transpose4x4(src + r0 * src_stride + c0, src_stride, add, dst + c0 * dst_stride + r0,
                   dst_stride);
    };
    for (; r + 8 <= rows; r += 8) {
      int64_t c = 0;
      for (; c + 8 <= cols; c += 8) {
        transpose8x8(src + r * src_stride + c, src_stride, add, dst + c * dst_stride + r,
                     dst_stride);
      }
      for (; c + 4 <= cols; c += 4) {
        tile4(r, c);
        tile4(r + 4, c);
      }
      scalar(r, r + 8, c, cols);
    }
    for (; r + 4 <= rows; r += 4) {
      int64_t c = 0;
      for (; c + 4 <= cols; c += 4) tile4(r, c);
      scalar(r, r + 4, c, cols);
    }
  }
  scalar(r, rows, 0, cols);
}

}  // namespace efflow::detail
