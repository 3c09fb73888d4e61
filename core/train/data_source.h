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
#include "efflow/policy/observation.h"
#include "efflow/policy/shapes.h"
#include "efflow/sim/task.h"
#include "efflow/sim/toy_task.h"

namespace efflow {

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
  // Rows `indices` as a policy at evaluation sees them (images centre-cropped).
  TrainingRows rows(std::span<const int64_t> indices) const {
    return gather(indices, nullptr, true);
  }
  // Rows `indices` for a training step: augmentations (random image crops) drawn from `rng`,
  // none for a source without images, so that its random stream is the trainer's alone.
  TrainingRows training_rows(std::span<const int64_t> indices, Rng& rng) const {
    return gather(indices, &rng, true);
  }
  // What the normalisers are fitted on: the actions and low-dim observations of every row
  // (images are not normalised, and all of them at once would not fit in memory).
  TrainingRows normalizer_rows() const;
  // How each observation key is made from a Task's observe() (simulated tasks; empty for toys).
  virtual std::vector<ObservationFeature> observation_features() const { return {}; }
  // Whether the demonstration file also holds held-out demos (a non-empty mask/valid), which
  // build_held_out_data (experiment.h) cuts into windows for the validation loss and the
  // one-step diagnostics; false for toys.
  virtual bool has_held_out_demos() const { return false; }

 protected:
  // `augment`: random crops from it, else centred; `images`: false leaves image keys out.
  virtual TrainingRows gather(std::span<const int64_t> indices, Rng* augment,
                              bool images) const = 0;
};

// The toy task's training set, drawn once from `rng`.
EFFLOW_EXPORT std::unique_ptr<DataSource> make_toy_data_source(const ToyTask& task, Rng& rng);

struct DemoDataOptions {
  std::string path;                   // robomimic-layout HDF5
  std::string mask = "train";         // the file's demos the windows come from (mask/<name>)
  int64_t demos = 0;                  // the first N demos of the mask; 0 = all of them
  std::vector<std::string> obs_keys;  // low-dim observation keys (robomimic names)
  std::vector<std::string> cameras;   // image observations obs/<camera>_image, [H, W, 3] bytes
  int64_t image_crop = 0;             // square patch cut from each image; 0 = the full image
  // Training windows turned about z by one random angle each (EquiDiff's rotation
  // augmentation): low-dim observations and actions by their symmetry, and the images of
  // `rotated_cameras` (views that turn with the scene) about their centre.
  bool rotation_augmentation = false;
  std::vector<std::string> rotated_cameras;
  int64_t obs_horizon = 2;   // To
  int64_t horizon = 16;      // Tp
  int64_t action_steps = 8;  // Ta (padding after a demo's end: Ta - 1)
};

// What demonstrations need to know of the task they come from: its name (for messages), its
// action size, how each observation key turns with the scene, and its cameras. A simulated
// task declares it (declaration_of); a data-only experiment (no task: block) declares it in
// its config (data.symmetry), for a dataset of a task efflow does not simulate.
struct TaskDeclaration {
  std::string name;
  int action_dim = 0;
  std::map<std::string, ObservationSymmetry> observation_symmetry;
  std::vector<std::string> cameras, cameras_turning_with_scene;
  int image_size = 0;  // the side of the images the task renders; 0: any
};
EFFLOW_EXPORT TaskDeclaration declaration_of(const Task& task);

// Reads the file once. UserError naming the file, demo and key for a missing dataset, or an
// action size other than the task's (7, converted to the 10-D pose), or a key the task gives no
// symmetry for, or a camera the task does not have, or images that are not [H, W, 3] bytes at
// least image_crop pixels wide.
EFFLOW_EXPORT std::unique_ptr<DataSource> make_demo_data_source(const DemoDataOptions& options,
                                                                const TaskDeclaration& task);
EFFLOW_EXPORT std::unique_ptr<DataSource> make_demo_data_source(const DemoDataOptions& options,
                                                                const Task& task);

}  // namespace efflow
