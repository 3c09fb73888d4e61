#include "efflow/train/data_source.h"

#include <algorithm>
#include <cmath>
#include <numeric>

#include "efflow/data/sequence_dataset.h"
#include "efflow/policy/pose.h"
#include "efflow/tensor/ops.h"

namespace efflow {
namespace {

std::vector<int64_t> every_row(int64_t n) {
  std::vector<int64_t> rows(n);
  std::iota(rows.begin(), rows.end(), 0);
  return rows;
}

class ToyDataSource : public DataSource {
 public:
  ToyDataSource(const ToyTask& task, Rng& rng)
      : name_(task.name()), shapes_(task.shapes()), data_(task.training_set(rng)) {}
  std::string description() const override {
    return name_ + " training set (" + std::to_string(size()) + " rows)";
  }
  const PolicyShapes& shapes() const override { return shapes_; }
  NormalizationPlan action_plan() const override {
    return NormalizationPlan::from_layout(shapes_.action_layout);
  }
  std::map<std::string, NormalizationPlan> observation_plans() const override {
    std::map<std::string, NormalizationPlan> plans;
    for (const auto& [key, spec] : shapes_.observations) {
      if (!spec.is_image) plans[key] = NormalizationPlan::from_layout(spec.layout);
    }
    return plans;
  }
  int64_t size() const override { return data_.actions.size(0); }

 protected:
  TrainingRows gather(std::span<const int64_t> indices, Rng*, bool) const override {
    const std::vector<int64_t> index(indices.begin(), indices.end());
    TrainingRows out;
    for (const auto& [key, x] : data_.observations)
      out.observations[key] = index_select(x, 0, index);
    out.actions = index_select(data_.actions, 0, index);
    return out;
  }

 private:
  std::string name_;
  PolicyShapes shapes_;
  ToyBatch data_;
};

// The reference's action plan for the 10-D pose: (x, y) one symmetric range, z min-max,
// rotation rows and gripper as they are.
NormalizationPlan pose10_plan() { return NormalizationPlan::pose10(); }

class DemoDataSource : public DataSource {
 public:
  DemoDataSource(const DemoDataOptions& options, const TaskDeclaration& task) : options_(options) {
    if (options.obs_horizon < 1 || options.horizon < options.obs_horizon ||
        options.action_steps < 1 || options.action_steps > options.horizon) {
      throw UserError(
          "data: expected 1 <= obs_horizon <= horizon and 1 <= action_steps <= "
          "horizon (got obs_horizon " +
          std::to_string(options.obs_horizon) + ", horizon " + std::to_string(options.horizon) +
          ", action_steps " + std::to_string(options.action_steps) + ")");
    }
    if (task.action_dim != kTaskActionDim) {
      throw UserError("data: task '" + task.name + "' takes " + std::to_string(task.action_dim) +
                      "-D actions; demonstrations are converted from 7-D (position, "
                      "axis-angle, gripper) to the 10-D pose");
    }
    // What the options alone decide is checked before the file is read.
    for (const std::string& camera : options.rotated_cameras) {
      if (std::find(options.cameras.begin(), options.cameras.end(), camera) ==
          options.cameras.end()) {
        throw UserError("data.rotated_cameras: '" + camera + "' is not one of data.cameras");
      }
    }
    if (options.rotation_augmentation) {
      const auto declared = task.observation_symmetry;
      for (const std::string& key : options.obs_keys) {
        auto it = declared.find(key);
        if (it != declared.end() && it->second == ObservationSymmetry::kNotEquivariant) {
          throw UserError("data.rotation_augmentation: observation '" + key +
                          "' does not turn with the scene (task '" + task.name +
                          "' declares it not equivariant); leave it out of data.obs_keys");
        }
      }
    }
    const data::RobomimicReader file(options.path);
    data::SequenceOptions seq;
    seq.horizon = static_cast<int>(options.horizon);
    seq.pad_before = static_cast<int>(options.obs_horizon - 1);
    seq.pad_after = static_cast<int>(options.action_steps - 1);
    seq.mask = options.mask;
    seq.max_demos = options.demos;
    std::vector<std::string> keys = {"actions"};
    for (const std::string& k : options.obs_keys) keys.push_back("obs/" + k);
    const std::vector<std::string> cameras = task.cameras;
    const std::vector<std::string> demos = file.demo_names();
    for (const std::string& camera : options.cameras) {
      if (std::find(cameras.begin(), cameras.end(), camera) == cameras.end()) {
        std::string all;
        for (const std::string& c : cameras) all += (all.empty() ? "" : ", ") + c;
        throw UserError("data.cameras: task '" + task.name + "' has no camera '" + camera +
                        "' (expected one of " + (all.empty() ? "none" : all) + ")");
      }
      keys.push_back("obs/" + camera + "_image");
      // The common case, a dataset collected without images, gets the way out in its message.
      if (!demos.empty() && !file.has(demos.front(), keys.back())) {
        throw UserError("'" + options.path + "': data/" + demos.front() + " has no dataset '" +
                        keys.back() + "' for data.cameras '" + camera +
                        "' (efflow collect --images stores the cameras' images)");
      }
    }
    windows_ = std::make_unique<data::SequenceDataset>(file, keys, seq);
    has_held_out_ = file.has_mask("valid") && !file.mask("valid").empty();
    if (options.demos > 0 && static_cast<int64_t>(windows_->demos().size()) < options.demos) {
      throw UserError("'" + options.path + "': data.demos is " + std::to_string(options.demos) +
                      " but mask/" + options.mask + " has only " +
                      std::to_string(windows_->demos().size()) + " demos");
    }
    const Shape& action_shape = windows_->step_shape("actions");
    if (action_shape != Shape{kTaskActionDim}) {
      throw UserError("'" + options.path + "': data/" + windows_->demos()[0] +
                      "/actions has rows of shape " + shape_string(action_shape) + ", task '" +
                      task.name + "' takes " + std::to_string(kTaskActionDim) + "-D actions");
    }
    windows_->convert_column("actions", {kPoseActionDim}, [](std::span<const float> a, float* out) {
      double in[kTaskActionDim];
      std::copy(a.begin(), a.end(), in);
      const std::array<double, kPoseActionDim> pose = pose10_from_task_action(in);
      std::copy(pose.begin(), pose.end(), out);
    });
    const auto symmetry = task.observation_symmetry;
    shapes_.action_dim = kPoseActionDim;
    shapes_.horizon = options.horizon;
    shapes_.obs_horizon = options.obs_horizon;
    shapes_.action_layout = PlanarLayout::pose10();
    for (const std::string& key : options.obs_keys) {
      auto it = symmetry.find(key);
      if (it == symmetry.end()) {
        throw UserError("data.obs_keys: task '" + task.name + "' declares no observation '" + key +
                        "'");
      }
      ObservationFeature f =
          observation_feature(key, it->second, windows_->step_shape("obs/" + key));
      if (f.feature_shape != f.raw_shape) {
        windows_->convert_column(
            "obs/" + key, f.feature_shape,
            [&f](std::span<const float> raw, float* out) { convert_observation(f, raw, out); });
      }
      shapes_.observations[key] = ObservationSpec{f.feature_shape, f.layout, false};
      features_.push_back(std::move(f));
    }
    const std::vector<std::string> turning = task.cameras_turning_with_scene;
    for (const std::string& camera : options.cameras) {
      ObservationFeature f = image_feature(camera + "_image", options.image_crop, task);
      const bool turns = std::find(turning.begin(), turning.end(), camera) != turning.end();
      shapes_.observations[f.key] = ObservationSpec{f.feature_shape, {}, true, turns};
      features_.push_back(std::move(f));
    }
  }

  std::string description() const override {
    return "'" + options_.path + "': " + std::to_string(windows_->demos().size()) + " demos, " +
           std::to_string(size()) + " windows";
  }
  const PolicyShapes& shapes() const override { return shapes_; }
  bool has_held_out_demos() const override { return has_held_out_; }
  NormalizationPlan action_plan() const override { return pose10_plan(); }
  std::map<std::string, NormalizationPlan> observation_plans() const override {
    std::map<std::string, NormalizationPlan> plans;
    for (const ObservationFeature& f : features_) plans[f.key] = f.plan;
    return plans;
  }
  int64_t size() const override { return windows_->size(); }
  std::vector<ObservationFeature> observation_features() const override { return features_; }

 protected:
  // The columns were converted once at load (actions to the 10-D pose, quaternions to
  // rotation rows): a batch only gathers, and keeps the window's first To observation steps
  // (Diffusion Policy's alignment). Images are cut from the bytes in the same pass.
  TrainingRows gather(std::span<const int64_t> indices, Rng* augment, bool images) const override {
    // One angle per window, drawn before the crops (only when augmenting rotations).
    std::vector<double> angles;
    if (augment && options_.rotation_augmentation) {
      for (size_t k = 0; k < indices.size(); ++k) angles.push_back(2 * M_PI * augment->uniform());
    }
    TensorDict raw = windows_->batch(indices);
    TrainingRows out;
    out.actions = std::move(raw.at("actions"));
    if (!angles.empty()) rotate_windows(out.actions, PlanarLayout::pose10(), angles);
    for (const ObservationFeature& f : features_) {
      const std::string key = "obs/" + f.key;
      if (!f.image) {
        Tensor x = slice(raw.at(key), 1, 0, shapes_.obs_horizon);
        if (!angles.empty()) rotate_windows(x, f.layout, angles);
        out.observations[f.key] = std::move(x);
      } else if (images) {
        const std::string camera = f.key.substr(0, f.key.size() - std::string("_image").size());
        const bool turns =
            std::find(options_.rotated_cameras.begin(), options_.rotated_cameras.end(), camera) !=
            options_.rotated_cameras.end();
        out.observations[f.key] = windows_->image_batch(
            key, indices, shapes_.obs_horizon, f.feature_shape[1], augment,
            turns ? std::span<const double>(angles) : std::span<const double>());
      }
    }
    return out;
  }

  // x [B, ..., layout.dim()] (float32, freshly made for this batch, so changed in place):
  // window k's planar vectors turned by angles[k].
  static void rotate_windows(Tensor& x, const PlanarLayout& layout,
                             const std::vector<double>& angles) {
    if (layout.vectors.empty()) return;
    float* p = x.data<float>();
    const int64_t d = layout.dim(), per_window = x.numel() / (x.size(0) * d);
    for (int64_t k = 0; k < x.size(0); ++k) {
      const double c = std::cos(angles[k]), s = std::sin(angles[k]);
      for (int64_t r = 0; r < per_window; ++r) {
        float* row = p + (k * per_window + r) * d;
        for (auto [i, j] : layout.vectors) {
          const double a = row[i], b = row[j];
          row[i] = static_cast<float>(c * a - s * b);
          row[j] = static_cast<float>(s * a + c * b);
        }
      }
    }
  }

 private:
  bool has_held_out_ = false;
  // A camera's feature: its images must be [H, W, 3] bytes with room for the crop, and of the
  // size the task renders, or the rollouts after training would feed the policy other images.
  ObservationFeature image_feature(const std::string& key, int64_t crop,
                                   const TaskDeclaration& task) const {
    ObservationFeature f;
    f.key = key;
    f.symmetry = ObservationSymmetry::kNotEquivariant;
    f.image = true;
    f.raw_shape = windows_->step_shape("obs/" + key);
    const Shape& s = f.raw_shape;
    if (s.size() != 3 || s[2] != 3) {
      throw UserError("'" + options_.path + "': data/" + windows_->demos()[0] + "/obs/" + key +
                      " has rows of shape " + shape_string(s) + ", expected RGB images [H, W, 3]");
    }
    if (const int64_t side = task.image_size; side > 0 && (s[0] != side || s[1] != side)) {
      throw UserError("'" + options_.path + "': data/" + windows_->demos()[0] + "/obs/" + key +
                      " holds " + std::to_string(s[0]) + "x" + std::to_string(s[1]) +
                      " images, but task '" + task.name + "' renders " + std::to_string(side) +
                      "x" + std::to_string(side) +
                      " (its rollouts would give the policy those): collect the dataset with "
                      "this task (efflow collect --images)");
    }
    if (crop == 0) crop = std::min(s[0], s[1]);
    if (crop > std::min(s[0], s[1])) {
      throw UserError("data.image_crop: " + std::to_string(crop) + " pixels do not fit the " +
                      std::to_string(s[0]) + "x" + std::to_string(s[1]) + " images of '" +
                      options_.path + "' (obs/" + key + ")");
    }
    f.feature_shape = {3, crop, crop};
    return f;
  }

  DemoDataOptions options_;
  std::unique_ptr<data::SequenceDataset> windows_;
  PolicyShapes shapes_;
  std::vector<ObservationFeature> features_;
};

}  // namespace

TrainingRows DataSource::normalizer_rows() const {
  const std::vector<int64_t> all = every_row(size());
  return gather(all, nullptr, false);
}

std::unique_ptr<DataSource> make_toy_data_source(const ToyTask& task, Rng& rng) {
  return std::make_unique<ToyDataSource>(task, rng);
}

TaskDeclaration declaration_of(const Task& task) {
  return {task.name(),
          task.action_dim(),
          task.observation_symmetry(),
          task.cameras(),
          task.cameras_turning_with_scene(),
          task.image_size()};
}

std::unique_ptr<DataSource> make_demo_data_source(const DemoDataOptions& options,
                                                  const TaskDeclaration& task) {
  return std::make_unique<DemoDataSource>(options, task);
}

std::unique_ptr<DataSource> make_demo_data_source(const DemoDataOptions& options,
                                                  const Task& task) {
  return make_demo_data_source(options, declaration_of(task));
}

}  // namespace efflow
