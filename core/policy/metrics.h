// Distribution metrics of the toy tasks.
#pragma once

#include "efflow/policy/sampler.h"

namespace efflow {

// Sliced Wasserstein-2 distance between two sample sets [N, ...] and [M, ...] (flattened per
// row): sqrt of the mean over `projections` random unit directions of the squared W2 distance
// of the 1-D projections (quantiles matched on a grid of max(N, M) points).
EFFLOW_EXPORT double sliced_wasserstein(const Tensor& a, const Tensor& b, int projections,
                                        Rng& rng);

// Mean over steps and samples of || v_{i+1} - v_i || (L2 over the action sequence), where
// v_i = (x_{i+1} - x_i) / (t_{i+1} - t_i) is taken from the sampler's recorded states and path
// times (SampleTrace), so it means the same for every method: 0 for a straight path, and
// independent of what the network predicts (velocity, epsilon or an average velocity). Needs
// at least two steps (three states).
EFFLOW_EXPORT double mean_velocity_change(const SampleTrace& trace);

}  // namespace efflow
