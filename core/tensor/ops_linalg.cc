// Matrix products on Eigen's GEMM (row-major maps over tensor storage, no copies), split over
// the thread pool by row blocks (parallel_gemm.h).
#include <Eigen/Core>

#include "efflow/tensor/ops.h"
#include "efflow/tensor/parallel_gemm.h"
#include "efflow/tensor/tensor_impl.h"
#include "efflow/tensor/threads.h"

namespace efflow {
namespace {

template <class T>
using RowMatrix = Eigen::Matrix<T, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;
template <class T>
using ConstMap = Eigen::Map<const RowMatrix<T>, Eigen::Aligned64>;
template <class T>
using Map = Eigen::Map<RowMatrix<T>, Eigen::Aligned64>;
template <class T>
using ConstMapU = Eigen::Map<const RowMatrix<T>>;
template <class T>
using MapU = Eigen::Map<RowMatrix<T>>;

// C[n, m] = op(A) op(B) with op = transpose where requested; plain 2-D tensors.
Tensor gemm(const Tensor& a, bool transpose_a, const Tensor& b, bool transpose_b) {
  const int64_t n = transpose_a ? a.size(1) : a.size(0);
  const int64_t k = transpose_a ? a.size(0) : a.size(1);
  const int64_t kb = transpose_b ? b.size(1) : b.size(0);
  const int64_t m = transpose_b ? b.size(0) : b.size(1);
  EFFLOW_CHECK(k == kb) << "matmul: inner dimensions " << shape_string(a.shape()) << " x "
                        << shape_string(b.shape()) << " do not match";
  Tensor out = Tensor::empty({n, m}, a.dtype());
  dispatch_dtype(a.dtype(), [&]<class T>() {
    ConstMap<T> A(a.data<T>(), a.size(0), a.size(1));
    ConstMap<T> B(b.data<T>(), b.size(0), b.size(1));
    Map<T> C(out.data<T>(), n, m);
    if (!transpose_a && !transpose_b) detail::parallel_product(C, A, B);
    if (!transpose_a && transpose_b) detail::parallel_product(C, A, B.transpose());
    if (transpose_a && !transpose_b) detail::parallel_product(C, A.transpose(), B);
    if (transpose_a && transpose_b) detail::parallel_product(C, A.transpose(), B.transpose());
  });
  return out;
}

Tensor matmul_2d(const Tensor& a, const Tensor& b) {
  Tensor out = gemm(a, false, b, false);
  if (needs_grad(a, b)) {
    record(
        out, {a, b},
        [a, b](const Tensor& g) {
          return Grads{a.requires_grad() ? gemm(g, false, b, true) : Tensor(),
                       b.requires_grad() ? gemm(a, true, g, false) : Tensor()};
        },
        "matmul");
  }
  return out;
}

// Batched product: out[i] = op(a[i]) op(b[i]); batches run in parallel, each GEMM serial.
Tensor batched_gemm(const Tensor& a, bool ta, const Tensor& b, bool tb) {
  const int64_t batch = a.size(0);
  EFFLOW_CHECK(b.size(0) == batch) << "bmm: batch sizes " << batch << " and " << b.size(0);
  const int64_t ar = a.size(1), ac = a.size(2), br = b.size(1), bc = b.size(2);
  const int64_t n = ta ? ac : ar, k = ta ? ar : ac, kb = tb ? bc : br, m = tb ? br : bc;
  EFFLOW_CHECK(k == kb) << "bmm: inner dimensions " << shape_string(a.shape()) << " x "
                        << shape_string(b.shape()) << " do not match";
  Tensor out = Tensor::empty({batch, n, m}, a.dtype());
  detail::count_multiply_adds(batch * n * k * m);
  dispatch_dtype(a.dtype(), [&]<class T>() {
    const T* pa = a.data<T>();
    const T* pb = b.data<T>();
    T* pc = out.data<T>();
    parallel_for(batch, 1, [&](int64_t begin, int64_t end) {
      for (int64_t i = begin; i < end; ++i) {
        ConstMapU<T> A(pa + i * ar * ac, ar, ac);
        ConstMapU<T> B(pb + i * br * bc, br, bc);
        MapU<T> C(pc + i * n * m, n, m);
        if (!ta && !tb) C.noalias() = A * B;
        if (!ta && tb) C.noalias() = A * B.transpose();
        if (ta && !tb) C.noalias() = A.transpose() * B;
        if (ta && tb) C.noalias() = A.transpose() * B.transpose();
      }
    });
  });
  return out;
}

}  // namespace

Tensor bmm(const Tensor& a, const Tensor& b) {
  check_same_dtype(a, b, "bmm");
  EFFLOW_CHECK(a.dim() == 3 && b.dim() == 3)
      << "bmm: expects 3-D tensors, got " << shape_string(a.shape()) << " and "
      << shape_string(b.shape());
  Tensor out = batched_gemm(a, false, b, false);
  if (needs_grad(a, b)) {
    record(
        out, {a, b},
        [a, b](const Tensor& g) {
          return Grads{a.requires_grad() ? batched_gemm(g, false, b, true) : Tensor(),
                       b.requires_grad() ? batched_gemm(a, true, g, false) : Tensor()};
        },
        "bmm");
  }
  return out;
}

Tensor matmul(const Tensor& a, const Tensor& b) {
  check_same_dtype(a, b, "matmul");
  if (a.dim() == 2 && b.dim() == 2) return matmul_2d(a, b);
  if (a.dim() == 3 && b.dim() == 3) return bmm(a, b);
  EFFLOW_CHECK(a.dim() >= 2 && b.dim() == 2)
      << "matmul: unsupported shapes " << shape_string(a.shape()) << " x "
      << shape_string(b.shape());
  Shape out_shape = a.shape();
  out_shape.back() = b.size(1);
  return reshape(matmul_2d(reshape(a, {-1, a.size(-1)}), b), out_shape);
}

Tensor linear(const Tensor& x, const Tensor& weight, const Tensor& bias) {
  check_same_dtype(x, weight, "linear");
  EFFLOW_CHECK(weight.dim() == 2 && x.dim() >= 1 && x.size(-1) == weight.size(1))
      << "linear: input " << shape_string(x.shape()) << " with weight "
      << shape_string(weight.shape());
  const int64_t in = weight.size(1), out_features = weight.size(0);
  const int64_t rows = x.numel() / in;
  Shape out_shape = x.shape();
  out_shape.back() = out_features;
  Tensor out = Tensor::empty(out_shape, x.dtype());
  dispatch_dtype(x.dtype(), [&]<class T>() {
    ConstMap<T> X(x.data<T>(), rows, in);
    ConstMap<T> W(weight.data<T>(), out_features, in);
    Map<T> Y(out.data<T>(), rows, out_features);
    detail::parallel_product(Y, X, W.transpose());
    if (bias.defined()) {
      EFFLOW_CHECK(bias.numel() == out_features) << "linear: bias " << shape_string(bias.shape());
      Eigen::Map<const Eigen::Matrix<T, 1, Eigen::Dynamic>> b(bias.data<T>(), out_features);
      Y.rowwise() += b;
    }
  });
  if (needs_grad(x, weight, bias)) {
    record(
        out, {x, weight, bias},
        [x, weight, bias, rows, in, out_features](const Tensor& g) {
          Tensor gx, gw, gb;
          dispatch_dtype(g.dtype(), [&]<class T>() {
            ConstMap<T> G(g.data<T>(), rows, out_features);
            if (x.requires_grad()) {
              gx = Tensor::empty(x.shape(), x.dtype());
              Map<T> GX(gx.data<T>(), rows, in);
              detail::parallel_product(GX, G, ConstMap<T>(weight.data<T>(), out_features, in));
            }
            if (weight.requires_grad()) {
              gw = Tensor::empty(weight.shape(), weight.dtype());
              Map<T> GW(gw.data<T>(), out_features, in);
              detail::parallel_product(GW, G.transpose(), ConstMap<T>(x.data<T>(), rows, in));
            }
            if (bias.defined() && bias.requires_grad()) {
              gb = Tensor::empty(bias.shape(), bias.dtype());
              Eigen::Map<Eigen::Matrix<T, 1, Eigen::Dynamic>> b(gb.data<T>(), out_features);
              b = G.colwise().sum();
            }
          });
          return Grads{gx, gw, gb};
        },
        "linear");
  }
  return out;
}

}  // namespace efflow
