// Eigen products split over the thread pool (threads.h) by blocks of rows of the result. Eigen's
// own GEMM threads were OpenMP's; efflow runs Eigen single-threaded and hands the row blocks to
// its pool instead. Block boundaries are multiples of 48 rows, a multiple of the row panel of
// Eigen's kernels (float and double, SSE to AVX-512), so a split product equals the unsplit one
// bit for bit and results do not depend on the thread count (tests/tensor/tensor_test.cc).
//
// Eigen's GEMM packs its operands into two buffers per product. Past Eigen's 128 KB stack limit
// (the UNet's middle convolutions) it allocates them on the heap at every call, which a deployed
// policy's decision must not do. serial_product hands Eigen's blocked GEMM buffers kept per
// thread instead (grown when a larger product needs them, never shrunk), with the blocking sizes
// Eigen itself would choose, so the results are Eigen's own bit for bit.
// Internal to core/tensor.
#pragma once

#include <Eigen/Core>
#include <algorithm>
#include <cstddef>
#include <cstdint>
#include <type_traits>

#include "efflow/tensor/product_count.h"
#include "efflow/tensor/threads.h"

namespace efflow::detail {

// Rows of the result per block, and the multiply-adds below which a product stays whole.
constexpr int64_t kGemmRowAlign = 48;
constexpr int64_t kGemmParallelWork = int64_t{1} << 20;

// This thread's packing buffer `which` (0: the left operand's, 1: the right's), at least `size`
// scalars, aligned as Eigen's kernels need.
template <class Scalar>
Scalar* gemm_packing_buffer(int which, size_t size) {
  struct Buffers {
    Scalar* data[2] = {nullptr, nullptr};
    size_t size[2] = {0, 0};
    ~Buffers() {
      for (Scalar* p : data) Eigen::internal::aligned_free(p);
    }
  };
  thread_local Buffers buffers;
  if (buffers.size[which] < size) {
    Eigen::internal::aligned_free(buffers.data[which]);
    buffers.data[which] = nullptr;  // stays valid if the allocation below throws
    buffers.size[which] = 0;
    buffers.data[which] =
        static_cast<Scalar*>(Eigen::internal::aligned_malloc(size * sizeof(Scalar)));
    buffers.size[which] = size;
  }
  return buffers.data[which];
}

// Eigen's GEMM blocking (gemm_blocking_space's sizes for one thread) over this thread's buffers.
template <class Scalar>
class PersistentGemmBlocking : public Eigen::internal::level3_blocking<Scalar, Scalar> {
 public:
  // `transposed`: the destination is row-major, which Eigen computes as the transposed product.
  PersistentGemmBlocking(Eigen::Index rows, Eigen::Index cols, Eigen::Index depth,
                         bool transposed) {
    this->m_mc = transposed ? cols : rows;
    this->m_nc = transposed ? rows : cols;
    this->m_kc = depth;
    Eigen::internal::computeProductBlockingSizes<Scalar, Scalar, 1, Eigen::Index>(
        this->m_kc, this->m_mc, this->m_nc, 1);
    this->m_blockA = gemm_packing_buffer<Scalar>(0, static_cast<size_t>(this->m_mc * this->m_kc));
    this->m_blockB = gemm_packing_buffer<Scalar>(1, static_cast<size_t>(this->m_kc * this->m_nc));
  }
};

// dst (+)= lhs * rhs on this thread, as Eigen's `dst.noalias() (+)= lhs * rhs` computes it. The
// products Eigen does not run through its blocked GEMM (tiny ones, matrix-vector) stay Eigen's:
// they allocate nothing on the heap.
template <class Dst, class Lhs, class Rhs>
void serial_product(Dst&& dst, const Lhs& lhs, const Rhs& rhs, bool accumulate) {
  using namespace Eigen;
  using Scalar = typename std::remove_reference_t<Dst>::Scalar;
  const Index rows = dst.rows(), cols = dst.cols(), depth = lhs.cols();
  if (rows + cols + depth < EIGEN_GEMM_TO_COEFFBASED_THRESHOLD || rows <= 1 || cols <= 1 ||
      depth == 0) {
    if (accumulate) {
      dst.noalias() += lhs * rhs;
    } else {
      dst.noalias() = lhs * rhs;
    }
    return;
  }
  using LhsTraits = internal::blas_traits<Lhs>;
  using RhsTraits = internal::blas_traits<Rhs>;
  // Maps, blocks and transposes of them: direct access, no copy.
  const auto& a = LhsTraits::extract(lhs);
  const auto& b = RhsTraits::extract(rhs);
  using A = std::remove_cvref_t<decltype(a)>;
  using B = std::remove_cvref_t<decltype(b)>;
  using D = std::remove_reference_t<Dst>;
  static_assert(
      std::is_same_v<typename A::Scalar, Scalar> && std::is_same_v<typename B::Scalar, Scalar>,
      "serial_product: one scalar type");
  constexpr int kLhsOrder = (A::Flags & RowMajorBit) ? RowMajor : ColMajor;
  constexpr int kRhsOrder = (B::Flags & RowMajorBit) ? RowMajor : ColMajor;
  constexpr int kDstOrder = (D::Flags & RowMajorBit) ? RowMajor : ColMajor;
  using Gemm =
      internal::general_matrix_matrix_product<Index, Scalar, kLhsOrder, LhsTraits::NeedToConjugate,
                                              Scalar, kRhsOrder, RhsTraits::NeedToConjugate,
                                              kDstOrder, D::InnerStrideAtCompileTime>;
  const Scalar alpha = LhsTraits::extractScalarFactor(lhs) * RhsTraits::extractScalarFactor(rhs);
  PersistentGemmBlocking<Scalar> blocking(rows, cols, depth, kDstOrder == RowMajor);
  if (!accumulate) dst.setZero();
  Gemm::run(rows, cols, depth, &a.coeffRef(0, 0), a.outerStride(), &b.coeffRef(0, 0),
            b.outerStride(), &dst.coeffRef(0, 0), dst.innerStride(), dst.outerStride(), alpha,
            blocking);
}

// dst (+)= lhs * rhs, where lhs and rhs are Eigen matrix expressions (maps, their transposes).
template <class Dst, class Lhs, class Rhs>
void parallel_product(Dst&& dst, const Lhs& lhs, const Rhs& rhs, bool accumulate = false) {
  const int64_t rows = dst.rows(), inner = lhs.cols(), cols = dst.cols();
  const int64_t work = rows * inner * cols;
  count_multiply_adds(work);
  const int64_t blocks = (rows + kGemmRowAlign - 1) / kGemmRowAlign;
  if (num_threads() <= 1 || blocks < 2 || work < kGemmParallelWork) {
    serial_product(dst, lhs, rhs, accumulate);
    return;
  }
  // Each chunk of blocks is at least a quarter of the threshold's work.
  const int64_t work_per_block = std::max<int64_t>(1, work / blocks);
  const int64_t grain = std::max<int64_t>(1, kGemmParallelWork / 4 / work_per_block);
  parallel_for(blocks, grain, [&](int64_t b0, int64_t b1) {
    const int64_t r0 = b0 * kGemmRowAlign, r1 = std::min(rows, b1 * kGemmRowAlign);
    serial_product(dst.middleRows(r0, r1 - r0), lhs.middleRows(r0, r1 - r0), rhs, accumulate);
  });
}

}  // namespace efflow::detail
