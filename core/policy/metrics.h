// Distribution metrics of the toy tasks.
#pragma once

#include "efflow/policy/sampler.h"

namespace efflow {

// Sliced Wasserstein-2 distance between two sample sets [N, ...] and [M, ...] (flattened per
// row): sqrt of the mean over `projections` random unit directions of the squared W2 distance
// of the 1-D projections (quantiles matched on a grid of max(N, M) points).
EFFLOW_EXPORT double sliced_wasserstein(const Tensor& a, const Tensor& b, int projections,
                                        Rng& rng);

// Mean over steps and samples of || u_{i+1} - u_i || (L2 over the action sequence), from a
// sampling trace: how much the velocity changes along the sampling path (0 for a straight
// flow). Needs at least two recorded evaluations.
EFFLOW_EXPORT double mean_velocity_change(const SampleTrace& trace);

}  // namespace efflow
