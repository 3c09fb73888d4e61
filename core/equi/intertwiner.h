// Bases of equivariant linear maps (intertwiners) and the basis expansion that turns learned
// coefficients into an equivariant weight.
//
// Hom_G(rho_in, rho_out) = { W : W rho_in(g) = rho_out(g) W for all g }. For a cyclic group the
// generator's equation implies all others, so each basis is the null space of one linear
// system, solved with an SVD in double and orthonormal (Frobenius inner product). Bases are
// computed once per pair of representations and cached for the life of the process.
//
// A weight between two field types is block-structured: the block between an input field of
// representation a and an output field of representation b is a combination of the basis of
// Hom(a, b) with its own coefficients. BasisExpansion does this for linear maps (spatial size
// 1) and for convolution filters (spatial size K*K, with a spatial basis supplied by the
// convolution), as one GEMM per pair of representation kinds.
#pragma once

#include <Eigen/Core>
#include <functional>
#include <memory>
#include <mutex>
#include <string>
#include <vector>

#include "efflow/equi/field_type.h"
#include "efflow/tensor/tensor.h"
#include "efflow_export.h"

namespace efflow::equi {

// Orthonormal basis of { W (rows x cols) : W a = b W } as the rows of the result, each row a
// row-major flattened W. a is cols x cols, b is rows x rows.
EFFLOW_EXPORT Eigen::MatrixXd solve_intertwiner_space(const Eigen::MatrixXd& a,
                                                      const Eigen::MatrixXd& b);

// Cached basis of Hom_G(in, out): [dim, out.size() * in.size()], rows row-major W.
EFFLOW_EXPORT const Eigen::MatrixXd& intertwiner_basis(const Representation& in,
                                                       const Representation& out);

// The whole basis of Hom_G(in, out) for field types, one out.size() x in.size() matrix per
// basis element (for tests and inspection; layers use BasisExpansion, which never builds it).
EFFLOW_EXPORT std::vector<Eigen::MatrixXd> intertwiner_basis(const FieldType& in,
                                                             const FieldType& out);

// Expands per-block coefficients into a weight [out.size(), in.size(), spatial_size].
class EFFLOW_EXPORT BasisExpansion {
 public:
  // Basis of the maps from one field of `in` to one field of `out`:
  // [dim, out.size() * in.size() * spatial_size], row-major (out component, in component, pos).
  using PairBasis =
      std::function<Eigen::MatrixXd(const Representation& in, const Representation& out)>;

  struct Block {
    std::string name;        // "regular_from_irrep1"
    int64_t out_fields = 0;  // fields of the output representation
    int64_t in_fields = 0;   // fields of the input representation
    int64_t basis_dim = 0;
    int out_rep = 0;  // indices into the distinct representations
    int in_rep = 0;
    int out_rep_size = 0;  // dimension of one output / input field
    int in_rep_size = 0;
    // Coefficient tensor shape [out_fields, in_fields, basis_dim].
    Shape coefficient_shape() const { return {out_fields, in_fields, basis_dim}; }
  };

  BasisExpansion(const FieldType& in, const FieldType& out, int64_t spatial_size,
                 const PairBasis& pair_basis);

  // Blocks with a non-empty basis, in a fixed order; expand() takes one tensor per block.
  const std::vector<Block>& blocks() const { return blocks_; }
  int64_t total_coefficients() const;
  // Differentiable: weight [out.size(), in.size(), spatial_size] in the coefficients' dtype.
  Tensor expand(const std::vector<Tensor>& coefficients) const;

 private:
  const Tensor& basis_tensor(size_t block, DType dtype) const;

  FieldType in_;
  FieldType out_;
  int64_t spatial_size_;
  std::vector<Representation> in_reps_, out_reps_;  // distinct representations
  std::vector<int64_t> in_count_, out_count_;       // fields per distinct representation
  std::vector<int64_t> in_order_, out_order_;       // channel -> position in the sorted layout
  bool in_sorted_ = true, out_sorted_ = true;       // sorted layout == actual layout
  std::vector<Block> blocks_;
  std::vector<Eigen::MatrixXd> basis_;  // per block, double
  mutable std::mutex tensor_mutex_;
  mutable std::vector<Tensor> basis_f32_, basis_f64_;
};

// Keeps an expanded weight while the parameters it came from are unchanged, so that inference
// pays the expansion once. The parameters are compared by value (a small copy of the
// coefficients), which catches optimiser steps, checkpoint loads and dtype changes alike.
// When a gradient is needed (grad mode on and a parameter requires grad) it always rebuilds.
class EFFLOW_EXPORT ExpandedWeightCache {
 public:
  Tensor get(const std::vector<Tensor>& parameters, const std::function<Tensor()>& build) const;

 private:
  mutable std::mutex mutex_;
  mutable std::vector<Tensor> snapshot_;
  mutable Tensor cached_;
};

}  // namespace efflow::equi
