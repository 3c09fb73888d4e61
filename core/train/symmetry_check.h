// Whether demonstrations fit the symmetry of an equivariant policy.
//
// A C_N-equivariant policy turns its actions with its observations. A planar action vector that
// points the same way in every demonstration (the gripper's yaw, where the expert never turns
// it) can then be produced only if some observation points one fixed way too: the policy turns
// the action against that reference. Without one, every input it could take the direction from
// turns with the scene, and the best it can learn is the direction at random around the circle.
// push_t was such a task while the TCP's orientation was not observed: its C8 policies commanded
// a random wrist yaw, 0.33 mean error per rotation entry against the plain UNet's 0.004
// (benchmarks/results/push_t.md, "The missing reference").
#pragma once

#include <string>
#include <vector>

#include "efflow/policy/geometry.h"
#include "efflow/tensor/tensor.h"
#include "efflow_export.h"

namespace efflow {

struct Experiment;
struct TrainingRows;

// A planar vector that points the same way in the data.
struct FixedDirection {
  int64_t x, y;      // the pair's dims in the layout
  double resultant;  // mean resultant length: 1 = exactly one direction in every row
};

// The planar pairs of `layout` whose direction is fixed in rows [M, D] (D = layout.dim()):
// mean resultant length |sum v| / sum |v| of at least `threshold`. A pair whose mean length is
// under `min_length` (a z axis pointing down has planar parts near 0) has no direction to keep
// and is skipped.
EFFLOW_EXPORT std::vector<FixedDirection> fixed_directions(const Tensor& rows,
                                                           const PlanarLayout& layout,
                                                           double threshold = 0.95,
                                                           double min_length = 1e-3);

// One line per planar action vector with a fixed direction when no observation has one, for an
// equivariant policy (its encoder's group order > 1), on its unturned training rows
// (experiment.data->normalizer_rows()); empty for a plain policy or data that fit.
EFFLOW_EXPORT std::vector<std::string> symmetry_warnings(const Experiment& experiment,
                                                         const TrainingRows& demonstrated);

}  // namespace efflow
