// Numerical equivariance checks (escnn's check_equivariance), used by the tests and by
// `efflow selfcheck`.
//
// For a function f of typed inputs, the error of element g is
//   || f(g.x) - g.f(x) || / || g.f(x) ||      (Frobenius norms over the whole batch)
// and the check reports the worst over the requested elements (all of C_N by default). g acts
// on a typed image [B, C, H, W] (channel axis 1, 4-D) by rotating the plane and the channels
// (image_rotation.h), and on every other typed tensor by the channel action only. With a
// mask radius, image outputs are compared only inside the centred disk, where a non-quarter
// rotation is defined.
#pragma once

#include <functional>
#include <string>
#include <vector>

#include "efflow/equi/module.h"

namespace efflow::equi {

struct EquivarianceCheckOptions {
  std::vector<int> elements;  // empty: every element of the group
  double mask_radius = -1;    // > 0: compare image outputs only inside this disk (pixels)
};

struct EquivarianceResult {
  double max_relative_error = 0;
  int worst_element = 0;
  std::vector<int> elements;
  std::vector<double> relative_errors;  // one per element
};

using TypedFunction = std::function<GeometricTensor(const std::vector<GeometricTensor>&)>;

// g acting on a typed tensor: spatial + channel for typed images, channel only otherwise.
EFFLOW_EXPORT GeometricTensor transform(const GeometricTensor& x, int g);

// Runs f under no-grad on x and on g.x for each element.
EFFLOW_EXPORT EquivarianceResult check_equivariance(const TypedFunction& f,
                                                    const std::vector<GeometricTensor>& inputs,
                                                    const EquivarianceCheckOptions& options = {});
EFFLOW_EXPORT EquivarianceResult check_equivariance(const EquiModule& module,
                                                    const GeometricTensor& input,
                                                    const EquivarianceCheckOptions& options = {});
// For untyped code (e.g. a plain nn layer): types and channel axes declared by the caller.
EFFLOW_EXPORT EquivarianceResult check_equivariance(const std::function<Tensor(const Tensor&)>& f,
                                                    const FieldType& in_type,
                                                    const FieldType& out_type, const Tensor& input,
                                                    int64_t in_channel_axis = -1,
                                                    int64_t out_channel_axis = -1,
                                                    const EquivarianceCheckOptions& options = {});

// Smooth test images [B, C, H, W]: random sums of broad Gaussian blobs, multiplied by a
// centred disk mask of `mask_radius` (so that rotating them loses nothing), for measuring the
// interpolation-limited error of non-quarter rotations.
EFFLOW_EXPORT Tensor smooth_test_images(int64_t batch, int64_t channels, int64_t size,
                                        double mask_radius, Rng& rng);

}  // namespace efflow::equi
