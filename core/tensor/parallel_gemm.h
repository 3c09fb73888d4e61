// Eigen products split over the thread pool (threads.h) by blocks of rows of the result. Eigen's
// own GEMM threads were OpenMP's; efflow runs Eigen single-threaded and hands the row blocks to
// its pool instead. Block boundaries are multiples of 48 rows, a multiple of the row panel of
// Eigen's kernels (float and double, SSE to AVX-512), so a split product equals the unsplit one
// bit for bit and results do not depend on the thread count (tests/tensor/tensor_test.cc).
// Internal to core/tensor.
#pragma once

#include <Eigen/Core>
#include <algorithm>
#include <cstdint>

#include "efflow/tensor/product_count.h"
#include "efflow/tensor/threads.h"

namespace efflow::detail {

// Rows of the result per block, and the multiply-adds below which a product stays whole.
constexpr int64_t kGemmRowAlign = 48;
constexpr int64_t kGemmParallelWork = int64_t{1} << 20;

// dst (+)= lhs * rhs, where lhs and rhs are Eigen matrix expressions (maps, their transposes).
template <class Dst, class Lhs, class Rhs>
void parallel_product(Dst&& dst, const Lhs& lhs, const Rhs& rhs, bool accumulate = false) {
  const int64_t rows = dst.rows(), inner = lhs.cols(), cols = dst.cols();
  const int64_t work = rows * inner * cols;
  count_multiply_adds(work);
  const int64_t blocks = (rows + kGemmRowAlign - 1) / kGemmRowAlign;
  if (num_threads() <= 1 || blocks < 2 || work < kGemmParallelWork) {
    if (accumulate) {
      dst.noalias() += lhs * rhs;
    } else {
      dst.noalias() = lhs * rhs;
    }
    return;
  }
  // Each chunk of blocks is at least a quarter of the threshold's work.
  const int64_t work_per_block = std::max<int64_t>(1, work / blocks);
  const int64_t grain = std::max<int64_t>(1, kGemmParallelWork / 4 / work_per_block);
  parallel_for(blocks, grain, [&](int64_t b0, int64_t b1) {
    const int64_t r0 = b0 * kGemmRowAlign, r1 = std::min(rows, b1 * kGemmRowAlign);
    auto part = dst.middleRows(r0, r1 - r0);
    if (accumulate) {
      part.noalias() += lhs.middleRows(r0, r1 - r0) * rhs;
    } else {
      part.noalias() = lhs.middleRows(r0, r1 - r0) * rhs;
    }
  });
}

}  // namespace efflow::detail
