// ToyTask: a known distribution of (observation, action sequence) pairs with no physics, for
// measuring what the paper claims on ground truth: sample quality per NFE, straightness of
// the sampling path, and equivariance. Plugins of kind "toy_task" (plugins/tasks/toy_*).
// It lives beside Task (task.h): the two kinds of task an experiment runs on, the toy ones
// without physics; policy/ knows neither.
#pragma once

#include "efflow/policy/shapes.h"

namespace efflow {

struct ToyBatch {
  TensorDict observations;  // name -> [N, To, ...]
  Tensor actions;           // [N, Tp, Da]
};

class EFFLOW_EXPORT ToyTask {
 public:
  static constexpr const char* kKind = "toy_task";
  virtual ~ToyTask() = default;

  virtual std::string name() const = 0;
  virtual PolicyShapes shapes() const = 0;
  // The training set (fixed by `rng`): what the policy may learn from.
  virtual ToyBatch training_set(Rng& rng) const = 0;
  // Observations the evaluation conditions on: the training observations for a conditional
  // task (the first `count`), `count` empty rows for an unconditional one.
  virtual TensorDict evaluation_observations(int64_t count, Rng& rng) const = 0;
  // Observations never seen in training (empty when the task has no such notion).
  virtual TensorDict heldout_observations(int64_t count, Rng& rng) const { return {}; }
  // For each of the `count` held-out observations, its distance (radians) to the nearest
  // training observation under the rotations by multiples of 2 pi / heldout_group_order():
  // an exactly C_N-equivariant model sees a held-out observation at distance 0 as a rotated
  // training one. Empty when the task has no held-out observations or no such notion.
  virtual std::vector<double> heldout_orbit_distance_rad(int64_t count) const { return {}; }
  virtual int64_t heldout_group_order() const { return 0; }
  // One fresh ground-truth action sequence per observation row: [N, Tp, Da].
  virtual Tensor sample_actions(const TensorDict& observations, int64_t rows, Rng& rng) const = 0;
  // The symmetry: rotation about the origin by `angle_rad` of observations and actions.
  // Tasks without it return false from rotatable().
  virtual bool rotatable() const { return false; }
  virtual TensorDict rotate_observations(const TensorDict& observations, double angle_rad) const {
    return observations;
  }
  virtual Tensor rotate_actions(const Tensor& actions, double angle_rad) const { return actions; }
};

// A 2-D Gaussian mixture whose samples are extended to short sequences: component c draws
// p ~ N(mean_c, std_c^2 I), then step k is p + k * step_c + N(0, jitter^2 I). With horizon 1
// it is the plain mixture. Shared by the toy tasks.
struct EFFLOW_EXPORT MixtureSequence2D {
  struct Component {
    double weight, mean_x, mean_y, std, step_x, step_y;
  };
  std::vector<Component> components;
  int64_t horizon = 1;
  double jitter = 0.02;
  // [rows, horizon, 2], each row rotated by angles[row] (empty: no rotation).
  Tensor sample(int64_t rows, Rng& rng, const std::vector<double>& angles = {}) const;
};

// Rotates the planar pairs of `layout` in the last axis of x by angle (scalars unchanged).
EFFLOW_EXPORT Tensor rotate_planar(const Tensor& x, const PlanarLayout& layout, double angle_rad);

}  // namespace efflow
