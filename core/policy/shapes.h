// What the components of a policy need to know to allocate their parameters: the shapes of
// the observations and actions and how they transform under rotations about z. The Policy
// fills this in from the task and the data, then calls each component's build().
#pragma once

#include <cstdint>
#include <map>
#include <string>

#include "efflow/policy/geometry.h"
#include "efflow/tensor/tensor.h"

namespace efflow {

// One observation key: its per-step shape (without batch and history) and, for low-dim
// features, how its flattened values rotate (empty vectors/scalars for images or unknown).
struct ObservationSpec {
  Shape shape;
  PlanarLayout layout;
  bool is_image = false;
  // Images: the camera turns exactly with the scene (Task::cameras_turning_with_scene).
  bool turns_with_scene = false;
};

struct PolicyShapes {
  int64_t action_dim = 0;   // Da
  int64_t horizon = 16;     // Tp, predicted steps
  int64_t obs_horizon = 2;  // To, observation history
  PlanarLayout action_layout;
  std::map<std::string, ObservationSpec> observations;
  // The objective's time units are multiplied by this before the field's time embedding
  // (99 for flow matching with t in [0, 1], as the reference; 1 for DDPM's integer steps).
  double time_embedding_scale = 99.0;
  // True when the objective passes a second time r (MeanFlow): the field then embeds t and r
  // separately and sums the embeddings.
  bool second_time = false;
};

// What an encoder produces: a flat condition [B, dim]. With group_order > 1 it is `dim / N`
// regular fields of C_N laid out field-major ([f0g0, f0g1, ..., f1g0, ...]), which equivariant
// fields consume as such.
struct ConditionSpec {
  int64_t dim = 0;
  int64_t group_order = 1;
};

// Named tensors (observations by key). Its nodes come from the block pool (tensor/block_pool.h),
// so the dicts a decision builds do not call malloc.
using TensorDict = std::map<std::string, Tensor, std::less<std::string>,
                            PoolAllocator<std::pair<const std::string, Tensor>>>;

}  // namespace efflow
