// EquiConv2d: convolution of typed images [B, C, H, W] (channel axis 1) that is equivariant
// to C_N rotating the plane and acting on the channels by the field types.
//
// Filters are a linear basis expansion (escnn's steerable filters): for each pair of
// representations (a -> b) the basis spans the filters W(p) [b x a] with
// W(R_g p) = rho_b(g) W(p) rho_a(g)^T, the condition for equivariance of a cross-correlation.
// It is built by group-averaging (the Reynolds projection) a smooth spatial basis -- Gaussian
// rings at radii 0..K/2 times angular harmonics cos(j phi), sin(j phi), j <= min(2 * radius,
// max_frequency),
// cut to a circular mask of radius K/2 + 0.5 -- sampled at the rotated grid points, then
// orthonormalised in double. Since the average holds as functions on the plane, the sampled
// filters satisfy the condition exactly wherever R_g maps the grid onto itself (quarter
// turns); for other angles (45 degrees for C8) equivariance is approximate, good on smooth
// inputs. The expanded filter is cached when no gradient is needed; the forward is one conv2d.
#pragma once

#include <memory>
#include <vector>

#include "efflow/equi/intertwiner.h"
#include "efflow/equi/module.h"
#include "efflow/tensor/ops.h"

namespace efflow::equi {

struct EquiConv2dOptions {
  int64_t kernel_size = 3;  // odd
  int64_t padding = -1;     // -1: kernel_size / 2 (same size for stride 1)
  int64_t stride = 1;       // > 1 is exact only where the strided grid is rotation symmetric
  bool bias = true;         // on the invariant part of the output only
  double ring_sigma = 0.6;  // width of the Gaussian rings, pixels
  // Highest angular frequency of the spatial basis (and at most 2 * ring radius). Frequencies
  // >= 3 alias onto the filter's low moments on a square grid (cos 4 phi looks invariant to
  // quarter turns but flips under 45 degrees), which is what dominates the error of
  // non-quarter rotations on smooth inputs; 2 keeps that error small.
  int max_frequency = 2;
};

// Orthonormal basis of equivariant K x K filters from one field of `in` to one of `out`:
// [dim, out.size() * in.size() * K * K], row-major (out component, in component, row, col).
// Cached per (group, representations, K, sigma).
EFFLOW_EXPORT const Eigen::MatrixXd& steerable_filter_basis(const Representation& in,
                                                            const Representation& out,
                                                            int64_t kernel_size, double ring_sigma,
                                                            int max_frequency = 2);

class EFFLOW_EXPORT EquiConv2d : public EquiModule {
 public:
  // Throws UserError for an even kernel, bad padding or stride, or mismatched groups.
  EquiConv2d(const FieldType& in_type, const FieldType& out_type, const EquiConv2dOptions& options,
             Rng& rng);
  std::string type_name() const override { return "EquiConv2d"; }
  GeometricTensor forward(const GeometricTensor& x) const override;

  // The expanded filter [out.size(), in.size(), K, K] and bias [out.size()] (may be undefined).
  Tensor weight() const;
  Tensor bias() const;
  const EquiConv2dOptions& options() const { return options_; }

 private:
  EquiConv2dOptions options_;
  BasisExpansion weight_expansion_;
  std::unique_ptr<BasisExpansion> bias_expansion_;
  std::vector<Tensor> weight_coefficients_;
  std::vector<Tensor> bias_coefficients_;
  ExpandedWeightCache weight_cache_;
  ExpandedWeightCache bias_cache_;
};

}  // namespace efflow::equi
