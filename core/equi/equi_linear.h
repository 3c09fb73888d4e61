// EquiLinear: the general equivariant linear map between two field types (channel axis last,
// x [..., in.size()] -> [..., out.size()]). weight = sum_i c_i B_i over the intertwiner basis
// (intertwiner.h) with learned coefficients c; the bias lives only on the invariant part of
// the output (trivial fields, and the constant vector of each regular field), since any other
// bias would break equivariance. Lifting irreps to regular fields (4 irrep1 + 2 trivial ->
// 64 regular) and projecting back are EquiLinear instances.
//
// The expanded weight is rebuilt on every forward that needs a gradient and cached otherwise
// (ExpandedWeightCache), so no-grad inference costs one GEMM.
#pragma once

#include <memory>
#include <vector>

#include "efflow/equi/intertwiner.h"
#include "efflow/equi/module.h"

namespace efflow::equi {

class EFFLOW_EXPORT EquiLinear : public EquiModule {
 public:
  // Coefficients drawn so that the expanded weight's entries have PyTorch Linear's default
  // variance (1 / (3 fan_in)); the bias likewise on the invariant subspace.
  EquiLinear(const FieldType& in_type, const FieldType& out_type, Rng& rng, bool bias = true);
  std::string type_name() const override { return "EquiLinear"; }
  GeometricTensor forward(const GeometricTensor& x) const override;
  // Plain-tensor form for callers that keep types themselves: x [..., in.size()].
  Tensor forward_tensor(const Tensor& x) const;

  // The expanded weight [out.size(), in.size()] and bias [out.size()] (undefined without).
  Tensor weight() const;
  Tensor bias() const;
  int64_t basis_size() const { return weight_expansion_.total_coefficients(); }

 private:
  BasisExpansion weight_expansion_;
  std::unique_ptr<BasisExpansion> bias_expansion_;  // null without bias or invariant part
  std::vector<Tensor> weight_coefficients_;
  std::vector<Tensor> bias_coefficients_;
  ExpandedWeightCache weight_cache_;
  ExpandedWeightCache bias_cache_;
};

// The pair basis of linear maps (spatial size 1): intertwiner_basis(in, out).
EFFLOW_EXPORT Eigen::MatrixXd linear_pair_basis(const Representation& in,
                                                const Representation& out);

// Draws float32 coefficients, one tensor per block of `expansion`, so that the expanded
// weight's entries have mean variance `entry_variance` (normal, drawn in double).
EFFLOW_EXPORT std::vector<Tensor> init_coefficients(const BasisExpansion& expansion,
                                                    int64_t spatial_size, double entry_variance,
                                                    Rng& rng);

}  // namespace efflow::equi
