// What the trainer learns from: rows of (observation history, action sequence). Two kinds:
//   toy:   a ToyTask's fixed training set (distributions with known ground truth);
//   demos: robomimic-layout demonstrations cut into Diffusion Policy's windows
//          (data::SequenceDataset), with the task's 7-D actions converted to the 10-D pose and
//          quaternion observations to rotation rows (policy/pose.h), typed by the task's
//          declared observation symmetry.
// The trainer sees only this interface, so one loop serves both.
//
// Depends on: policy (shapes, normalisers, pose), data (datasets), sim (Task symmetry).
#pragma once

#include <map>
#include <memory>
#include <span>
#include <string>
#include <vector>

#include "efflow/policy/normalizer.h"
#include "efflow/policy/shapes.h"
#include "efflow/sim/task.h"
#include "efflow/sim/toy_task.h"

namespace efflow {

// One low-dim observation as the policy sees it: the raw key of the task/dataset, its symmetry,
// and the feature it becomes (quaternions become 6 rotation-row values).
struct ObservationFeature {
  std::string key;
  ObservationSymmetry symmetry = ObservationSymmetry::kInvariant;
  Shape raw_shape;      // per step, as stored
  Shape feature_shape;  // per step, as the policy sees it
  PlanarLayout layout;  // of the flattened feature (empty for kNotEquivariant)
  NormalizationPlan plan;
  int64_t raw_size() const { return shape_numel(raw_shape); }
  int64_t feature_size() const { return shape_numel(feature_shape); }
};

struct TrainingRows {
  TensorDict observations;  // key -> [B, To, ...]
  Tensor actions;           // [B, Tp, Da]
};

class EFFLOW_EXPORT DataSource {
 public:
  virtual ~DataSource() = default;
  virtual std::string description() const = 0;  // one line for logs
  // What the policy is built for (observations, actions, horizons, symmetry layouts).
  virtual const PolicyShapes& shapes() const = 0;
  virtual NormalizationPlan action_plan() const = 0;
  virtual std::map<std::string, NormalizationPlan> observation_plans() const = 0;
  virtual int64_t size() const = 0;  // rows (windows) to sample from
  virtual TrainingRows rows(std::span<const int64_t> indices) const = 0;
  // What the normalisers are fitted on: all rows.
  TrainingRows all_rows() const;
  // How each observation key is made from a Task's observe() (simulated tasks; empty for toys).
  virtual std::vector<ObservationFeature> observation_features() const { return {}; }
};

// The toy task's training set, drawn once from `rng`.
EFFLOW_EXPORT std::unique_ptr<DataSource> make_toy_data_source(const ToyTask& task, Rng& rng);

// UserError naming the key when the raw shape does not fit the symmetry.
EFFLOW_EXPORT ObservationFeature observation_feature(const std::string& key,
                                                     ObservationSymmetry symmetry,
                                                     const Shape& raw_shape);
// raw [raw_size] -> out [feature_size].
EFFLOW_EXPORT void convert_observation(const ObservationFeature& feature,
                                       std::span<const float> raw, float* out);

struct DemoDataOptions {
  std::string path;                   // robomimic-layout HDF5
  int64_t demos = 0;                  // the first N demos of mask/train; 0 = all of them
  std::vector<std::string> obs_keys;  // low-dim observation keys (robomimic names)
  int64_t obs_horizon = 2;            // To
  int64_t horizon = 16;               // Tp
  int64_t action_steps = 8;           // Ta (padding after a demo's end: Ta - 1)
};

// Reads the file once. UserError naming the file, demo and key for a missing dataset, or an
// action size other than the task's (7, converted to the 10-D pose), or a key the task gives no
// symmetry for.
EFFLOW_EXPORT std::unique_ptr<DataSource> make_demo_data_source(const DemoDataOptions& options,
                                                                const Task& task);

}  // namespace efflow
