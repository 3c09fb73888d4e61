// Observations between a task (or a robot) and a policy: the raw arrays a task gives, how each
// key moves when the scene turns about the vertical axis, and the feature the policy sees
// (quaternions become 6 rotation-row values; camera bytes become a centred [3, crop, crop] patch
// in [0, 1]). One conversion for training windows, rollouts and the deployable runtime, so
// that a policy sees the same numbers everywhere.
//
// Depends on: tensor (Shape, Tensor), policy/geometry.h, policy/normalizer.h, policy/pose.h.
#pragma once

#include <cstdint>
#include <deque>
#include <map>
#include <span>
#include <string>
#include <vector>

#include "efflow/policy/geometry.h"
#include "efflow/policy/normalizer.h"
#include "efflow/policy/shapes.h"
#include "efflow/tensor/tensor.h"

namespace efflow {

// One named observation: row-major values with a shape. Exactly one of `f32` / `u8` is used
// (images are uint8 [H, W, 3], everything else float32).
struct ObservationArray {
  Shape shape;
  std::vector<float> f32;
  std::vector<uint8_t> u8;
  bool is_image() const { return !u8.empty(); }
};
using ObservationDict = std::map<std::string, ObservationArray>;

// How a low-dim observation turns when the scene turns about the vertical axis (the symmetry
// of the equivariant policies), so that the policy side can type it:
//   kPosition      [3]: (x, y) turn as a planar vector, z stays
//   kQuaternion    [4]: (x, y, z, w) of an orientation; it turns at half the angle, so the
//                  policy converts it to the first two rows of its matrix (column pairs turn)
//   kPlanarPoints  [N, 2]: N planar vectors
//   kInvariant     any shape: unchanged (gripper opening)
//   kNotEquivariant: changes with the scene in no fixed way (joint angles of the arm, whose
//                  base does not turn): an equivariant encoder refuses it
enum class ObservationSymmetry {
  kPosition,
  kQuaternion,
  kPlanarPoints,
  kInvariant,
  kNotEquivariant
};
// "position", "quaternion", "planar points", "invariant", "not equivariant".
EFFLOW_EXPORT const char* symmetry_name(ObservationSymmetry symmetry);

// One observation as the policy sees it: the raw key of the task/dataset, its symmetry, and
// the feature it becomes.
struct ObservationFeature {
  std::string key;
  ObservationSymmetry symmetry = ObservationSymmetry::kInvariant;
  Shape raw_shape;      // per step, as stored
  Shape feature_shape;  // per step, as the policy sees it
  PlanarLayout layout;  // of the flattened feature (empty for kNotEquivariant and images)
  NormalizationPlan plan;
  bool image = false;  // raw rows are uint8 [H, W, 3]; feature_shape is [3, crop, crop]
  int64_t raw_size() const { return shape_numel(raw_shape); }
  int64_t feature_size() const { return shape_numel(feature_shape); }
};

// UserError naming the key when the raw shape does not fit the symmetry.
EFFLOW_EXPORT ObservationFeature observation_feature(const std::string& key,
                                                     ObservationSymmetry symmetry,
                                                     const Shape& raw_shape);
// raw [raw_size] -> out [feature_size], for a low-dim feature.
EFFLOW_EXPORT void convert_observation(const ObservationFeature& feature,
                                       std::span<const float> raw, float* out);
// A camera feature: `feature.raw_shape` bytes -> the centred [3, crop, crop] patch at `out`.
EFFLOW_EXPORT void convert_image_observation(const ObservationFeature& feature,
                                             std::span<const uint8_t> raw, float* out);
// One image, rows [H, W, C] of bytes (`hwc` of shape {H, W, C}), cut to the size x size patch
// whose top-left pixel is (top, left), as [C, size, size] floats in [0, 1] at `out`.
EFFLOW_EXPORT void image_patch_chw(const uint8_t* hwc, const Shape& shape, int64_t top,
                                   int64_t left, int64_t size, float* out);

// UserError "observation 'KEY': ..." unless every feature's key is in `observation` with the
// raw shape and size the policy was trained on (and, with `finite`, only finite values).
EFFLOW_EXPORT void check_observation(const ObservationDict& observation,
                                     const std::vector<ObservationFeature>& features, bool finite);

// The policy's observation history [1, To, ...] per feature from the last To observations of
// `history` (oldest first; the first one repeated while there are fewer, as the training
// windows' padding). UserError naming the key for an observation that is missing or has
// another shape than the policy was trained on.
EFFLOW_EXPORT TensorDict observation_history(std::span<const ObservationDict* const> history,
                                             const std::vector<ObservationFeature>& features,
                                             int64_t to);
// The same into `out`, whose entries are assigned in place when it already holds the features'
// keys (a runtime's every decision): a key is not copied again, and one longer than a
// std::string holds inline is not allocated again.
EFFLOW_EXPORT void observation_history(std::span<const ObservationDict* const> history,
                                       const std::vector<ObservationFeature>& features, int64_t to,
                                       TensorDict& out);

}  // namespace efflow
