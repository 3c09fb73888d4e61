// The demonstration data source on a tiny dataset that the test collects with lift's expert:
// shapes, Diffusion Policy's windows with 7-D actions converted to the 10-D pose and quaternions
// to rotation rows, data.demos taking the first demos of mask/train, and bad input refused with
// a message that says which file, demo and key.
#include "efflow/train/data_source.h"

#include <gtest/gtest.h>
#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>

#include "../support/user_error.h"
#include "efflow/data/checkpoint_file.h"
#include "efflow/data/robomimic.h"
#include "efflow/data/sequence_dataset.h"
#include "efflow/equi/image_rotation.h"
#include "efflow/policy/pose.h"
#include "efflow/train/collect.h"
#include "efflow/train/evaluate.h"
#include "efflow/train/experiment.h"
#include "efflow/train/trainer.h"
#include "plugins/tasks/lift/lift_task.h"

namespace efflow {
namespace {

constexpr int64_t kTo = 2, kTp = 16, kTa = 8;
const std::vector<std::string> kKeys = {"robot0_eef_pos", "robot0_eef_quat", "robot0_gripper_qpos",
                                        "cube_pos", "cube_quat"};

bool is_quat(const std::string& key) {
  return key.size() > 5 && key.substr(key.size() - 5) == "_quat";
}

// Successful lift D0 demos from lift's expert.
std::vector<data::Demo> collect_lift_demos(int episodes, uint64_t seed, bool with_images) {
  std::vector<data::Demo> kept;
  CollectOptions options;
  options.variant = "D0";
  options.episodes = episodes;
  options.seed = seed;
  options.with_images = with_images;
  collect_demos([] { return std::make_shared<tasks::LiftTask>(); }, options,
                [&](const data::Demo& d) { kept.push_back(d); }, {});
  return kept;
}

// Three demos, collected once per test program (ctest runs every test as its own program, so
// this is per test there).
const std::vector<data::Demo>& lift_demos() {
  static const std::vector<data::Demo> demos = collect_lift_demos(3, 5, false);
  return demos;
}

// Two demos with every camera's 84x84 images.
const std::vector<data::Demo>& lift_demos_with_images() {
  static const std::vector<data::Demo> demos = collect_lift_demos(2, 7, true);
  return demos;
}

class DemoDataSourceTest : public ::testing::Test {
 protected:
  void SetUp() override { ASSERT_EQ(lift_demos().size(), 3u); }
  void TearDown() override {
    for (const std::string& p : written_) std::filesystem::remove(p);
  }
  // Writes `demos` to a file of this test's own (tests may run in parallel). With three demos
  // the writer's 10% validation split is demo_2, so mask/train is demo_0, demo_1.
  std::string write(const std::string& name, const std::vector<data::Demo>& demos) {
    const auto* info = ::testing::UnitTest::GetInstance()->current_test_info();
    const std::string path = (std::filesystem::temp_directory_path() /
                              ("efflow_data_source_" + std::string(info->name()) + "_" + name +
                               "_" + std::to_string(::getpid()) + ".hdf5"))
                                 .string();
    data::RobomimicWriter writer(path, R"({"env_name": "lift"})");
    for (const data::Demo& d : demos) writer.add_demo(d);
    writer.finish();
    written_.push_back(path);
    return path;
  }
  DemoDataOptions options(const std::string& path, int64_t demos = 0) const {
    DemoDataOptions o;
    o.path = path;
    o.demos = demos;
    o.obs_keys = kKeys;
    o.obs_horizon = kTo;
    o.horizon = kTp;
    o.action_steps = kTa;
    return o;
  }
  tasks::LiftTask task_;  // never reset: the trainer types keys with a fresh task

 private:
  std::vector<std::string> written_;
};

// What rows() should give, computed from the stored arrays: windows start at -(To - 1) .. T -
// Tp + (Ta - 1) of each demo in turn, steps outside the demo repeat its first or last step.
struct ExpectedRows {
  int64_t count = 0;
  std::vector<double> actions;                         // [rows, Tp, 10]
  std::map<std::string, std::vector<double>> history;  // key -> [rows, To, feature]
};

ExpectedRows expected_rows(const data::RobomimicReader& file,
                           const std::vector<std::string>& demos) {
  ExpectedRows e;
  for (const std::string& demo : demos) {
    const data::Array a = file.read(demo, "actions");
    std::map<std::string, data::Array> obs;
    for (const std::string& key : kKeys) obs[key] = file.read(demo, "obs/" + key);
    const int64_t t = a.rows();
    for (int64_t start = -(kTo - 1); start <= t - kTp + (kTa - 1); ++start) {
      ++e.count;
      auto step = [&](int64_t j) { return std::clamp<int64_t>(start + j, 0, t - 1); };
      for (int64_t j = 0; j < kTp; ++j) {
        const std::array<double, 10> p =
            pose10_from_task_action(std::span<const double>(&a.values[step(j) * 7], 7));
        e.actions.insert(e.actions.end(), p.begin(), p.end());
      }
      for (const std::string& key : kKeys) {
        const data::Array& x = obs.at(key);
        // (Array::row_size() is not exported from the core library.)
        int64_t n = 1;
        for (size_t d = 1; d < x.shape.size(); ++d) n *= x.shape[d];
        for (int64_t j = 0; j < kTo; ++j) {
          const double* raw = &x.values[step(j) * n];
          std::vector<double>& out = e.history[key];
          if (is_quat(key)) {
            const std::array<double, 6> rows =
                rotation6d_from_quat_xyzw(std::span<const double>(raw, 4));
            out.insert(out.end(), rows.begin(), rows.end());
          } else {
            out.insert(out.end(), raw, raw + n);
          }
        }
      }
    }
  }
  return e;
}

void expect_rows_are(const DataSource& source, const ExpectedRows& e) {
  ASSERT_EQ(source.size(), e.count);
  const TrainingRows rows = source.normalizer_rows();
  ASSERT_EQ(rows.actions.shape(), (Shape{e.count, kTp, 10}));
  const std::vector<double> actions = rows.actions.to_vector();
  for (size_t i = 0; i < actions.size(); ++i)
    ASSERT_NEAR(actions[i], e.actions[i], 1e-5)
        << "row " << i / (kTp * 10) << " step " << i / 10 % kTp << " value " << i % 10;
  for (const std::string& key : kKeys) {
    const int64_t n = is_quat(key) ? 6 : (key == "robot0_gripper_qpos" ? 2 : 3);
    ASSERT_EQ(rows.observations.at(key).shape(), (Shape{e.count, kTo, n})) << key;
    const std::vector<double> got = rows.observations.at(key).to_vector();
    const std::vector<double>& want = e.history.at(key);
    for (size_t i = 0; i < got.size(); ++i)
      ASSERT_NEAR(got[i], want[i], 1e-6)
          << key << " row " << i / (kTo * n) << " step " << i / n % kTo << " value " << i % n;
  }
}

TEST_F(DemoDataSourceTest, ShapesAreThePoseActionsAndTheFeaturesOfEachKey) {
  const std::string path = write("lift", lift_demos());
  const std::unique_ptr<DataSource> source = make_demo_data_source(options(path), task_);
  const PolicyShapes& s = source->shapes();
  EXPECT_EQ(s.action_dim, 10);
  EXPECT_EQ(s.horizon, kTp);
  EXPECT_EQ(s.obs_horizon, kTo);
  EXPECT_EQ(s.action_layout.to_string(), PlanarLayout::pose10().to_string());
  ASSERT_EQ(s.observations.size(), kKeys.size());
  const std::map<std::string, Shape> want = {{"robot0_eef_pos", {3}},
                                             {"robot0_eef_quat", {6}},
                                             {"robot0_gripper_qpos", {2}},
                                             {"cube_pos", {3}},
                                             {"cube_quat", {6}}};
  for (const auto& [key, shape] : want) {
    ASSERT_TRUE(s.observations.contains(key)) << key;
    EXPECT_EQ(s.observations.at(key).shape, shape) << key;
    EXPECT_FALSE(s.observations.at(key).is_image) << key;
    EXPECT_EQ(s.observations.at(key).layout.dim(), shape_numel(shape)) << key;
  }
  // The features say how a Task's observe() becomes these, in the order of obs_keys.
  const std::vector<ObservationFeature> features = source->observation_features();
  ASSERT_EQ(features.size(), kKeys.size());
  for (size_t i = 0; i < kKeys.size(); ++i) {
    EXPECT_EQ(features[i].key, kKeys[i]);
    EXPECT_EQ(features[i].feature_shape, want.at(kKeys[i]));
    EXPECT_EQ(features[i].raw_shape, is_quat(kKeys[i]) ? Shape{4} : (i == 2 ? Shape{2} : Shape{3}));
  }
  EXPECT_EQ(features[1].symmetry, ObservationSymmetry::kQuaternion);
  EXPECT_EQ(features[2].symmetry, ObservationSymmetry::kInvariant);
  EXPECT_EQ(features[3].symmetry, ObservationSymmetry::kPosition);
}

TEST_F(DemoDataSourceTest, RowsAreTheStoredWindowsConverted) {
  const std::string path = write("lift", lift_demos());
  const std::unique_ptr<DataSource> source = make_demo_data_source(options(path), task_);
  const data::RobomimicReader file(path);
  ASSERT_EQ(file.mask("train"), (std::vector<std::string>{"demo_0", "demo_1"}));
  expect_rows_are(*source, expected_rows(file, file.mask("train")));

  // Written out for the first window, whose history is the first step repeated (pad_before =
  // To - 1): its actions are a0, a0, a1, ...; both of its observations are o0.
  const std::vector<int64_t> first = {0};
  const TrainingRows row = source->rows(first);
  const data::Array a = file.read("demo_0", "actions");
  const std::vector<double> actions = row.actions.to_vector();
  for (int64_t j = 0; j < kTp; ++j) {
    const int64_t stored = std::max<int64_t>(j - 1, 0);
    const std::array<double, 10> p =
        pose10_from_task_action(std::span<const double>(&a.values[stored * 7], 7));
    for (int i = 0; i < 10; ++i) EXPECT_NEAR(actions[j * 10 + i], p[i], 1e-5) << j << " " << i;
  }
  const data::Array quat = file.read("demo_0", "obs/cube_quat");
  const std::array<double, 6> r0 =
      rotation6d_from_quat_xyzw(std::span<const double>(&quat.values[0], 4));
  const std::vector<double> cube_quat = row.observations.at("cube_quat").to_vector();
  const data::Array eef = file.read("demo_0", "obs/robot0_eef_pos");
  const std::vector<double> eef_pos = row.observations.at("robot0_eef_pos").to_vector();
  for (int64_t j = 0; j < kTo; ++j) {
    for (int i = 0; i < 6; ++i) EXPECT_NEAR(cube_quat[j * 6 + i], r0[i], 1e-6) << j << " " << i;
    for (int i = 0; i < 3; ++i) EXPECT_NEAR(eef_pos[j * 3 + i], eef.values[i], 1e-6) << j;
  }
  // The expert moves, so a padded window is not every window's shape: the second one starts at
  // the demo's first step.
  EXPECT_NE(source->rows(std::vector<int64_t>{1}).actions.to_vector(), actions);
}

TEST_F(DemoDataSourceTest, DemosTakesTheFirstDemosOfTheTrainMask) {
  const std::string path = write("lift", lift_demos());
  const data::RobomimicReader file(path);
  const std::vector<std::string> train = file.mask("train");
  ASSERT_EQ(train.size(), 2u);
  {
    const std::unique_ptr<DataSource> one = make_demo_data_source(options(path, 1), task_);
    SCOPED_TRACE("demos = 1");
    expect_rows_are(*one, expected_rows(file, {train[0]}));
  }
  {
    const std::unique_ptr<DataSource> two = make_demo_data_source(options(path, 2), task_);
    SCOPED_TRACE("demos = 2");
    expect_rows_are(*two, expected_rows(file, train));
  }
  try {
    make_demo_data_source(options(path, 3), task_);
    ADD_FAILURE() << "data.demos = 3 with 2 train demos was accepted";
  } catch (const UserError& e) {
    const std::string what = e.what();
    EXPECT_NE(what.find(path), std::string::npos) << what;
    EXPECT_NE(what.find("3"), std::string::npos) << what;
  }
}

// The message of the UserError that make_demo_data_source throws ("" when it throws none).
std::string refusal(const DemoDataOptions& options, const Task& task) {
  try {
    make_demo_data_source(options, task);
  } catch (const UserError& e) {
    return e.what();
  }
  return "";
}

TEST_F(DemoDataSourceTest, BadInputIsRefusedNamingTheFileDemoAndKey) {
  const std::string path = write("lift", lift_demos());
  {
    DemoDataOptions o = options(path);
    o.obs_keys.push_back("cube_velocity");
    const std::string what = refusal(o, task_);
    ASSERT_FALSE(what.empty()) << "a key the file does not have was accepted";
    EXPECT_NE(what.find(path), std::string::npos) << what;
    EXPECT_NE(what.find("demo_0"), std::string::npos) << what;
    EXPECT_NE(what.find("cube_velocity"), std::string::npos) << what;
  }
  {
    std::vector<data::Demo> six = lift_demos();
    for (data::Demo& d : six)
      for (std::vector<double>& a : d.actions) a.resize(6);
    const std::string six_path = write("six", six);
    const std::string what = refusal(options(six_path), task_);
    ASSERT_FALSE(what.empty()) << "[T, 6] actions were accepted";
    EXPECT_NE(what.find(six_path), std::string::npos) << what;
    EXPECT_NE(what.find("actions"), std::string::npos) << what;
  }
  {
    // In the file, but lift declares no symmetry for it: the policy could not type it.
    std::vector<data::Demo> extra = lift_demos();
    for (data::Demo& d : extra)
      for (ObservationDict& o : d.obs) o["cube_color"] = ObservationArray{{3}, {1, 0, 0}, {}};
    const std::string extra_path = write("extra", extra);
    DemoDataOptions o = options(extra_path);
    o.obs_keys.push_back("cube_color");
    const std::string what = refusal(o, task_);
    ASSERT_FALSE(what.empty()) << "a key without a declared symmetry was accepted";
    EXPECT_NE(what.find("cube_color"), std::string::npos) << what;
    // The same file is fine without that key.
    EXPECT_EQ(refusal(options(extra_path), task_), "");
  }
}

// Cameras: [3, crop, crop] patches of the stored 84x84 bytes, channel first in [0, 1],
// centred for evaluation and drawn at random offsets for training (from the trainer's
// generator, which a source without images leaves alone); never fitted by the normalisers.
TEST_F(DemoDataSourceTest, CamerasBecomeCroppedPatches) {
  const std::string path = write("images", lift_demos_with_images());
  DemoDataOptions o = options(path);
  o.cameras = {"agentview", "robot0_eye_in_hand"};
  o.image_crop = 76;
  const std::unique_ptr<DataSource> source = make_demo_data_source(o, task_);
  const PolicyShapes& s = source->shapes();
  ASSERT_TRUE(s.observations.contains("agentview_image"));
  EXPECT_TRUE(s.observations.at("agentview_image").is_image);
  EXPECT_EQ(s.observations.at("agentview_image").shape, (Shape{3, 76, 76}));
  // The side view does not turn with the scene (the task says which one does: the birdview).
  EXPECT_FALSE(s.observations.at("agentview_image").turns_with_scene);
  EXPECT_EQ(task_.cameras_turning_with_scene(), std::vector<std::string>{"birdview"});
  EXPECT_EQ(s.observations.size(), kKeys.size() + 2);
  const std::vector<ObservationFeature> features = source->observation_features();
  ASSERT_EQ(features.size(), kKeys.size() + 2);
  EXPECT_TRUE(features.back().image);
  EXPECT_EQ(features.back().key, "robot0_eye_in_hand_image");
  EXPECT_EQ(features.back().raw_shape, (Shape{84, 84, 3}));

  // Window 1 starts at the demo's first step: its history is steps 0 and 1.
  const data::RobomimicReader file(path);
  const data::Array stored = file.read("demo_0", "obs/agentview_image");
  ASSERT_EQ(stored.shape, (std::vector<int64_t>{stored.rows(), 84, 84, 3}));
  auto byte = [&](int64_t t, int64_t y, int64_t x, int64_t c) {
    return stored.bytes[((t * 84 + y) * 84 + x) * 3 + c] / 255.0f;
  };
  const std::vector<int64_t> second = {1};
  const TrainingRows centred = source->rows(second);
  const Tensor& image = centred.observations.at("agentview_image");
  ASSERT_EQ(image.shape(), (Shape{1, kTo, 3, 76, 76}));
  const float* v = image.data<float>();
  for (int64_t j = 0; j < kTo; ++j)
    for (int64_t c = 0; c < 3; ++c)
      for (int64_t y : {0, 37, 75})
        for (int64_t x : {0, 50, 75})
          ASSERT_FLOAT_EQ(v[((j * 3 + c) * 76 + y) * 76 + x], byte(j, y + 4, x + 4, c))
              << j << c << y << x;
  // The same conversion at evaluation, from a Task's observation.
  std::vector<float> patch(3 * 76 * 76);
  convert_image_observation(features[kKeys.size()],
                            std::span<const uint8_t>(stored.bytes.data(), 84 * 84 * 3),
                            patch.data());
  EXPECT_EQ(patch, std::vector<float>(v, v + patch.size()));

  // Training draws its crops: somewhere in 8 draws of 8 patches, one that is not centred.
  Rng rng(11);
  const std::string before = rng.state();
  bool moved = false;
  for (int draw = 0; draw < 8 && !moved; ++draw) {
    const TrainingRows random = source->training_rows(std::vector<int64_t>(8, 1), rng);
    const std::vector<double> r = random.observations.at("agentview_image").to_vector();
    for (int k = 0; k < 8 && !moved; ++k)
      moved = !std::equal(v, v + 3 * 76 * 76, r.begin() + k * kTo * 3 * 76 * 76);
  }
  EXPECT_TRUE(moved);
  EXPECT_NE(rng.state(), before);
  const std::unique_ptr<DataSource> state_only = make_demo_data_source(options(path), task_);
  Rng untouched(11);
  state_only->training_rows(std::vector<int64_t>{0, 1}, untouched);
  EXPECT_EQ(untouched.state(), before);

  const TrainingRows fitted = source->normalizer_rows();
  EXPECT_FALSE(fitted.observations.contains("agentview_image"));
  EXPECT_TRUE(fitted.observations.contains("cube_pos"));
}

// Rotation augmentation: each training window turned by one angle, the same for its actions,
// its low-dim observations (positions and rotation rows) and its rotated camera's images; an
// eye-in-hand view that does not turn is left as it is. A quarter turn of an image is the pixel
// permutation the equivariance checks use.
TEST_F(DemoDataSourceTest, RotationAugmentationTurnsEachWindowConsistently) {
  const std::string path = write("images", lift_demos_with_images());
  DemoDataOptions o = options(path);
  o.cameras = {"birdview", "robot0_eye_in_hand"};
  o.rotation_augmentation = true;
  o.rotated_cameras = {"birdview"};
  const std::unique_ptr<DataSource> source = make_demo_data_source(o, task_);
  EXPECT_TRUE(source->shapes().observations.at("birdview_image").turns_with_scene);
  // Windows of demo_0 (its starts run from -1 to length - Tp + Ta - 1): window i starts at i - 1.
  const std::vector<int64_t> windows = {1, 4, 8};
  const TrainingRows plain = source->rows(windows);  // evaluation: never turned
  Rng rng(5);
  const TrainingRows turned = source->training_rows(windows, rng);
  const data::RobomimicReader file(path);
  const data::Array bird = file.read("demo_0", "obs/birdview_image");
  ASSERT_GT(bird.rows() - kTp + kTa + 1, windows.back());
  for (size_t k = 0; k < windows.size(); ++k) {
    // The angle, from the first step's end-effector (x, y).
    auto at = [&](const TrainingRows& r, const std::string& key, int64_t i) {
      const Tensor& x = r.observations.at(key);
      return x.to_vector()[k * (x.numel() / x.size(0)) + i];
    };
    const double angle =
        std::atan2(at(turned, "robot0_eef_pos", 1), at(turned, "robot0_eef_pos", 0)) -
        std::atan2(at(plain, "robot0_eef_pos", 1), at(plain, "robot0_eef_pos", 0));
    EXPECT_GT(std::abs(std::remainder(angle, 2 * M_PI)), 1e-3) << "window " << windows[k];
    const double c = std::cos(angle), s = std::sin(angle);
    auto expect_turned = [&](const std::vector<double>& a, const std::vector<double>& b,
                             int64_t offset, int64_t i, int64_t j, const std::string& what) {
      EXPECT_NEAR(b[offset + i], c * a[offset + i] - s * a[offset + j], 1e-4) << what;
      EXPECT_NEAR(b[offset + j], s * a[offset + i] + c * a[offset + j], 1e-4) << what;
    };
    const std::vector<double> pa = plain.actions.to_vector(), ta = turned.actions.to_vector();
    for (int64_t t = 0; t < kTp; ++t) {
      const int64_t row = (static_cast<int64_t>(k) * kTp + t) * 10;
      expect_turned(pa, ta, row, 0, 1, "action position");
      expect_turned(pa, ta, row, 3, 6, "action rotation column 0");
      EXPECT_FLOAT_EQ(ta[row + 2], pa[row + 2]);  // z
      EXPECT_FLOAT_EQ(ta[row + 9], pa[row + 9]);  // gripper
    }
    const std::vector<double> pq = plain.observations.at("cube_quat").to_vector(),
                              tq = turned.observations.at("cube_quat").to_vector();
    expect_turned(pq, tq, static_cast<int64_t>(k) * kTo * 6, 1, 4, "cube rotation rows");
    const std::vector<double> pc = plain.observations.at("cube_pos").to_vector(),
                              tc = turned.observations.at("cube_pos").to_vector();
    expect_turned(pc, tc, static_cast<int64_t>(k) * kTo * 3, 0, 1, "cube position");
    // The eye-in-hand view is not turned.
    const Tensor& hand_plain = plain.observations.at("robot0_eye_in_hand_image");
    const Tensor& hand_turned = turned.observations.at("robot0_eye_in_hand_image");
    EXPECT_EQ(hand_plain.to_vector(), hand_turned.to_vector());
    // The bird view is: its first step is the stored image turned by the window's angle.
    const int64_t start = windows[k] - 1;
    std::vector<float> expected(3 * 84 * 84);
    data::rotated_image_patch_chw(bird.bytes.data() + std::max<int64_t>(start, 0) * 84 * 84 * 3,
                                  {84, 84, 3}, angle, 0, 0, 84, expected.data());
    const std::vector<double> got = turned.observations.at("birdview_image").to_vector();
    double worst = 0;
    for (size_t i = 0; i < expected.size(); ++i)
      worst = std::max(worst, std::abs(got[k * kTo * expected.size() + i] - expected[i]));
    EXPECT_LE(worst, 2e-3) << "window " << windows[k] << " angle " << angle;
  }
  // A quarter turn is the pixel permutation of equi/image_rotation.h.
  std::vector<float> straight(3 * 84 * 84), quarter(3 * 84 * 84);
  data::image_patch_chw(bird.bytes.data(), {84, 84, 3}, 0, 0, 84, straight.data());
  data::rotated_image_patch_chw(bird.bytes.data(), {84, 84, 3}, M_PI / 2, 0, 0, 84, quarter.data());
  const std::vector<double> permuted =
      equi::rotate_image_plane(
          Tensor::from_vector({1, 3, 84, 84}, std::span<const float>(straight)),
          equi::CyclicGroup(4), 1)
          .to_vector();
  for (size_t i = 0; i < quarter.size(); ++i) ASSERT_NEAR(quarter[i], permuted[i], 1e-5) << i;

  DemoDataOptions bad = o;
  bad.rotated_cameras = {"agentview"};
  EXPECT_NE(
      refusal(bad, task_).find("data.rotated_cameras: 'agentview' is not one of data.cameras"),
      std::string::npos);
  bad = o;
  bad.obs_keys.push_back("robot0_joint_pos");
  EXPECT_NE(refusal(bad, task_).find("observation 'robot0_joint_pos' does not turn with the scene"),
            std::string::npos);
}

TEST_F(DemoDataSourceTest, CamerasTheTaskOrTheFileLacksAreRefusedNamingThem) {
  const std::string with_images = write("images", lift_demos_with_images());
  const std::string without = write("state", lift_demos());
  DemoDataOptions o = options(with_images);
  o.cameras = {"frontview"};
  std::string what = refusal(o, task_);
  EXPECT_NE(what.find("data.cameras: task 'lift' has no camera 'frontview'"), std::string::npos)
      << what;
  o = options(without);
  o.cameras = {"agentview"};
  what = refusal(o, task_);
  EXPECT_NE(what.find(without), std::string::npos) << what;
  EXPECT_NE(what.find("obs/agentview_image"), std::string::npos) << what;
  o = options(with_images);
  o.cameras = {"agentview"};
  o.image_crop = 100;
  what = refusal(o, task_);
  EXPECT_NE(what.find("data.image_crop: 100 pixels do not fit the 84x84 images"), std::string::npos)
      << what;
  // Images of another size than the task renders train, then fail the first rollout (after
  // training): refused when the data is read, before any step.
  std::vector<data::Demo> small = lift_demos_with_images();
  for (data::Demo& d : small)
    for (ObservationDict& obs : d.obs) {
      ObservationArray& image = obs.at("agentview_image");
      image.shape = {64, 64, 3};
      image.u8.assign(64 * 64 * 3, 128);
    }
  o = options(write("small_images", small));
  o.cameras = {"agentview"};
  o.image_crop = 60;
  what = refusal(o, task_);
  EXPECT_NE(what.find("obs/agentview_image holds 64x64 images, but task 'lift' renders 84x84"),
            std::string::npos)
      << what;
}

}  // namespace
}  // namespace efflow

namespace efflow {
namespace {

namespace fs = std::filesystem;

// Image policies end to end, small: Diffusion Policy's ResNet encoder (narrow) on one camera
// with the proprioception under the plain field, and the paper's encoder (an equivariant trunk
// on the agent view, a ResNet on the eye-in-hand view) under the equivariant one, each trained
// a few steps and evaluated by rollouts that render the cameras.
TEST_F(DemoDataSourceTest, ImagePoliciesTrainAndAreEvaluatedByRollouts) {
  const std::string path = write("images_e2e", lift_demos_with_images());
  const std::vector<std::vector<std::string>> policies = {
      {"policy=nonequi", "data.cameras=[agentview]",
       "policy.encoder={type: image_cnn, base_width: 4, channels_per_group: 2, feature_dim: 8, "
       "num_keypoints: 4}"},
      {"policy=efficientflow", "data.cameras=[agentview,robot0_eye_in_hand]",
       "policy.encoder={type: image_equi, stage_fields: [2, 2, 2, 2], blocks_per_stage: 1, "
       "trunk_out_fields: 2, plain_base_width: 4, plain_channels_per_group: 2, "
       "plain_feature_dim: 4, out_fields: 2}",
       "policy.velocity_field.down_dims=[8,8]"}};
  for (const std::vector<std::string>& policy : policies) {
    SCOPED_TRACE(policy[0]);
    const fs::path run =
        fs::temp_directory_path() / ("efflow_image_train_" + std::to_string(::getpid()));
    fs::remove_all(run);
    std::vector<std::string> overrides = {
        "task=lift_d0",
        "data.path=" + path,
        "data.obs_keys=[robot0_eef_pos,robot0_eef_quat,robot0_gripper_qpos]",
        "data.image_crop=76",
        "policy.velocity_field.down_dims=[8,16]",
        "train.steps=2",
        "train.batch_size=4",
        "train.warmup_steps=1",
        "eval.episodes=1",
        "eval.max_steps=16"};
    overrides.insert(overrides.end(), policy.begin(), policy.end());
    const Config config = Config::load(
        std::string(EFFLOW_SOURCE_DIR) + "/configs/experiments/bullet_state.yaml", overrides);
    const Registry& registry = Registry::global();
    validate_experiment(config, registry);
    const TrainOutcome outcome = train_experiment(config, registry, run.string());
    EXPECT_EQ(outcome.steps, 2);
    EXPECT_GE(outcome.last_success_rate, 0.0);
    const auto j = nlohmann::json::parse(evaluate_sim_run(run.string(), registry, {}));
    ASSERT_EQ(j["results"].size(), 3u);  // NFE 1, 3, 5
    // The rollout ran to eval.max_steps, or ended early on a success (which even a two-step
    // policy may reach: one did under clang's sanitizer build).
    const nlohmann::json& episode = j["results"][0]["episodes"][0];
    if (episode["success"].get<bool>()) {
      EXPECT_LE(episode["steps"].get<int>(), 16);
    } else {
      EXPECT_EQ(episode["steps"], 16);
    }
    fs::remove_all(run);
  }
}

// An observation the task declares not equivariant cannot be typed by an equivariant encoder:
// refused with one message naming the key when the policy is built, before any training step
// and before the run directory exists.
TEST_F(DemoDataSourceTest, AKeyAnEquivariantEncoderCannotTypeIsRefusedBeforeTraining) {
  const std::string path = write("joints", lift_demos());
  const fs::path run =
      fs::temp_directory_path() / ("efflow_untyped_key_" + std::to_string(::getpid()));
  fs::remove_all(run);
  const Config config =
      Config::load(std::string(EFFLOW_SOURCE_DIR) + "/configs/experiments/bullet_state.yaml",
                   {"task=lift_d0", "policy=efficientflow", "data.path=" + path,
                    "data.obs_keys=[robot0_eef_pos,robot0_joint_pos]",
                    "policy.velocity_field.down_dims=[8,16]", "train.steps=2"});
  const Registry& registry = Registry::global();
  const std::string expected =
      "state_equi: observation 'robot0_joint_pos' does not turn with the scene";
  // Validation builds the policy on the data's shapes (config --check, sweep --dry-run)...
  try {
    validate_experiment(config, registry);
    ADD_FAILURE() << "validation passed an equivariant encoder on a key it cannot type";
  } catch (const UserError& e) {
    EXPECT_NE(std::string(e.what()).find(expected), std::string::npos) << e.what();
  }
  // ...and train, which validates without that and builds the experiment first, refuses it
  // before a step, leaving no run directory.
  validate_experiment(config, registry, {.require_data = true, .build_on_data = false});
  try {
    train_experiment(config, registry, run.string());
    ADD_FAILURE() << "trained an equivariant encoder on a key it cannot type";
  } catch (const UserError& e) {
    EXPECT_NE(std::string(e.what()).find(expected), std::string::npos) << e.what();
  }
  EXPECT_FALSE(fs::exists(run));
}

// The whole path on a simulated task, small: demonstrations -> efflow's trainer (state
// policy, rollouts during training) -> efflow eval's eval.json. Success is not asserted (a
// few steps learn nothing); the files and their fields are.
TEST_F(DemoDataSourceTest, TrainerTrainsFromDemonstrationsAndEvaluatesByRollouts) {
  const std::string path = write("e2e", lift_demos());
  const fs::path run =
      fs::temp_directory_path() / ("efflow_sim_train_" + std::to_string(::getpid()));
  fs::remove_all(run);
  const Config config =
      Config::load(std::string(EFFLOW_SOURCE_DIR) + "/configs/experiments/bullet_state.yaml",
                   {"task=lift_d0", "policy=nonequi", "data.path=" + path,
                    "policy.velocity_field.down_dims=[8,16]", "train.steps=4", "train.log_every=2",
                    "train.checkpoint_every=2", "train.warmup_steps=1", "eval.every=2",
                    "eval.episodes=2", "eval.workers=2", "eval.max_steps=16"});
  const Registry& registry = Registry::global();
  validate_experiment(config, registry);
  const TrainOutcome outcome = train_experiment(config, registry, run.string());
  EXPECT_GE(outcome.last_success_rate, 0.0);
  for (const char* f : {"checkpoints/best.h5", "checkpoints/final.h5", "metrics.jsonl"}) {
    EXPECT_TRUE(fs::exists(run / f)) << f;
  }
  int evaluations = 0;
  std::ifstream metrics(run / "metrics.jsonl");
  for (std::string line; std::getline(metrics, line);) {
    const auto j = nlohmann::json::parse(line);
    if (j.contains("eval")) {
      ++evaluations;
      EXPECT_TRUE(j["eval"].contains("success_nfe1")) << line;
      // Lift's reward is its success, so its score (mean best reward) is its success rate.
      EXPECT_EQ(j["eval"]["score_nfe1"], j["eval"]["success_nfe1"]) << line;
      // Along 10 Euler steps (eval.velocity_nfe) on fixed training windows: a path that is not
      // straight yet, so a positive number.
      ASSERT_TRUE(j.contains("velocity_change")) << line;
      EXPECT_GT(j["velocity_change"].get<double>(), 0.0) << line;
    }
  }
  EXPECT_EQ(evaluations, 2);  // at step 2 and at the end

  SimEvalOverrides overrides;
  overrides.checkpoint = "best";
  overrides.nfe = {1, 2};
  const auto j = nlohmann::json::parse(evaluate_sim_run(run.string(), registry, overrides));
  ASSERT_EQ(j["results"].size(), 2u);
  for (const auto& r : j["results"]) {
    ASSERT_EQ(r["episodes"].size(), 2u);
    EXPECT_GE(r["decision_ms_median"].get<double>(), 0.0);
    // Evaluation seeds are disjoint from the demonstrations' (collect: seed * 1000003 + k).
    for (const auto& e : r["episodes"]) {
      EXPECT_GE(e["seed"].get<uint64_t>(), kEvalSeedBase);
      EXPECT_EQ(e["best_reward"].get<double>(), e["success"].get<bool>() ? 1.0 : 0.0);
    }
    EXPECT_EQ(r["score"], r["success_rate"]);
  }
  EXPECT_TRUE(fs::exists(run / "eval.json"));
  EXPECT_EQ(j["velocity_nfe"], 10);
  EXPECT_GT(j["velocity_change"].get<double>(), 0.0);
  fs::remove_all(run);
}

// A DDPM-trained policy is evaluated with its own chain (NFE 100) and, through
// eval.extra_sampler, with DDIM: in-training metrics and efflow eval label each result by its
// sampler, and efflow eval --sampler swaps the sampler for the NFEs given.
TEST_F(DemoDataSourceTest, DiffusionPolicyIsEvaluatedWithItsChainAndWithDdim) {
  const std::string path = write("ddpm", lift_demos());
  const fs::path run =
      fs::temp_directory_path() / ("efflow_sim_ddpm_" + std::to_string(::getpid()));
  fs::remove_all(run);
  const Config config = Config::load(
      std::string(EFFLOW_SOURCE_DIR) + "/configs/experiments/bullet_state.yaml",
      {"task=lift_d0", "policy=dp_c", "data.path=" + path, "policy.velocity_field.down_dims=[8,16]",
       "train.steps=2", "train.warmup_steps=1", "eval.episodes=1", "eval.max_steps=8"});
  const Registry& registry = Registry::global();
  validate_experiment(config, registry);
  train_experiment(config, registry, run.string());
  std::ifstream metrics(run / "metrics.jsonl");
  int evaluations = 0;
  for (std::string line; std::getline(metrics, line);) {
    const auto j = nlohmann::json::parse(line);
    if (!j.contains("eval")) continue;
    ++evaluations;
    EXPECT_TRUE(j["eval"].contains("success_nfe100")) << line;
    EXPECT_TRUE(j["eval"].contains("success_ddim_nfe10")) << line;
    EXPECT_GE(j["eval_s"].get<double>(), 0.0) << line;
    // Measured along the whole chain: DDPM's sampler refuses any count but its 100 steps.
    EXPECT_GT(j.value("velocity_change", 0.0), 0.0) << line;
  }
  EXPECT_EQ(evaluations, 1);

  const auto both = nlohmann::json::parse(evaluate_sim_run(run.string(), registry, {}));
  ASSERT_EQ(both["results"].size(), 2u);
  EXPECT_EQ(both["results"][0]["sampler"], "ddpm");
  EXPECT_EQ(both["results"][0]["nfe"], 100);
  EXPECT_EQ(both["results"][1]["sampler"], "ddim");
  EXPECT_EQ(both["results"][1]["label"], "ddim_nfe10");
  EXPECT_EQ(both["velocity_nfe"], 100);

  SimEvalOverrides swapped;
  swapped.sampler = "ddim";
  swapped.nfe = {2};
  const auto one = nlohmann::json::parse(evaluate_sim_run(run.string(), registry, swapped));
  ASSERT_EQ(one["results"].size(), 1u);
  EXPECT_EQ(one["results"][0]["sampler"], "ddim");
  EXPECT_EQ(one["results"][0]["nfe"], 2);

  SimEvalOverrides unknown;
  unknown.sampler = "nosuch";
  try {
    evaluate_sim_run(run.string(), registry, unknown);
    ADD_FAILURE() << "an unknown sampler was accepted";
  } catch (const UserError& e) {
    EXPECT_NE(std::string(e.what()).find("--sampler"), std::string::npos) << e.what();
  }
  // The chain alone refuses another NFE rather than silently running 100 steps.
  SimEvalOverrides ten;
  ten.nfe = {10};
  EXPECT_THROW(evaluate_sim_run(run.string(), registry, ten), UserError);
  fs::remove_all(run);
}

// eval.slow_nfe / eval.slow_every: the DDPM chain runs at every second evaluation and at the
// end, DDIM at every one; a slow_every that no evaluation reaches is refused naming the key.
TEST_F(DemoDataSourceTest, SlowNfesRunOnlyEverySlowEveryStepsAndAtTheEnd) {
  const std::string path = write("slow", lift_demos());
  const fs::path run =
      fs::temp_directory_path() / ("efflow_sim_slow_" + std::to_string(::getpid()));
  fs::remove_all(run);
  const std::vector<std::string> base = {
      "task=lift_d0",      "policy=dp_c",
      "data.path=" + path, "policy.velocity_field.down_dims=[8,16]",
      "train.steps=5",     "train.warmup_steps=1",
      "eval.episodes=1",   "eval.max_steps=8",
      "eval.every=1",      "eval.slow_nfe=50"};
  const std::string experiment =
      std::string(EFFLOW_SOURCE_DIR) + "/configs/experiments/bullet_state.yaml";
  const Registry& registry = Registry::global();
  std::vector<std::string> overrides = base;
  overrides.push_back("eval.slow_every=2");
  const Config config = Config::load(experiment, overrides);
  validate_experiment(config, registry);
  train_experiment(config, registry, run.string());
  std::ifstream metrics(run / "metrics.jsonl");
  std::vector<int64_t> chain_steps, ddim_steps;
  for (std::string line; std::getline(metrics, line);) {
    const auto j = nlohmann::json::parse(line);
    if (!j.contains("eval")) continue;
    if (j["eval"].contains("success_nfe100")) chain_steps.push_back(j["step"]);
    if (j["eval"].contains("success_ddim_nfe10")) ddim_steps.push_back(j["step"]);
  }
  EXPECT_EQ(chain_steps, (std::vector<int64_t>{2, 4, 5}));
  EXPECT_EQ(ddim_steps, (std::vector<int64_t>{1, 2, 3, 4, 5}));
  // best.h5 follows the first NFE (the chain), so it comes from an evaluation that ran it.
  EXPECT_EQ(nn::load_archive((run / "checkpoints" / "best.h5").string()).int_attribute("step") % 2,
            0);
  // efflow eval is one evaluation at the end: every NFE runs.
  const auto both = nlohmann::json::parse(evaluate_sim_run(run.string(), registry, {}));
  EXPECT_EQ(both["results"].size(), 2u);
  fs::remove_all(run);

  const std::vector<std::pair<std::string, std::string>> cases = {
      {"eval.every=2", "eval.slow_every=3"}, {"eval.slow_every=0", "eval.slow_nfe=5"}};
  for (const auto& [other, bad] : cases) {
    std::vector<std::string> wrong = base;
    wrong.insert(wrong.end(), {other, bad});
    const Config config = Config::load(experiment, wrong);
    try {
      validate_experiment(config, registry);
      ADD_FAILURE() << bad << " passed validation";
    } catch (const UserError& e) {
      const std::string key = bad.substr(0, bad.find('='));
      EXPECT_NE(std::string(e.what()).find(key + ": "), std::string::npos) << e.what();
    }
    try {
      train_experiment(config, registry, run.string());
      ADD_FAILURE() << bad << " was accepted";
    } catch (const UserError& e) {
      const std::string key = bad.substr(0, bad.find('='));
      EXPECT_NE(std::string(e.what()).find(key), std::string::npos) << e.what();
    }
    EXPECT_FALSE(fs::exists(run)) << bad;
  }
}

}  // namespace
}  // namespace efflow

namespace efflow {
namespace {

// A data-only experiment (no task: block) types its observations by data.symmetry and trains
// on its held-out demos' validation loss; what it lacks or misdeclares is one message naming
// the key, before anything is built.
TEST_F(DemoDataSourceTest, DataOnlyExperimentsAreDeclaredByTheirSymmetry) {
  const std::string path = write("data_only", lift_demos());
  const std::string config_path =
      std::string(EFFLOW_SOURCE_DIR) + "/configs/experiments/data_only.yaml";
  auto config = [&](std::vector<std::string> overrides) {
    overrides.insert(overrides.begin(), "data.path=" + path);
    return Config::load(config_path, overrides);
  };
  const Registry& registry = Registry::global();
  // As shipped (lift's keys, declared): valid, and built data-only with the declared layouts.
  const Config good = config({});
  validate_experiment(good, registry);
  const Experiment e = build_experiment(good, registry, 0);
  EXPECT_TRUE(e.data_only);
  EXPECT_EQ(e.task_name, "data-only");
  const auto features = e.data->observation_features();
  ASSERT_EQ(features.size(), kKeys.size());
  EXPECT_EQ(features[1].symmetry, ObservationSymmetry::kQuaternion);
  EXPECT_EQ(features[1].feature_shape, (Shape{6}));  // rotation rows, as for a task

  auto refused = [&](std::vector<std::string> overrides) {
    const Config c = config(std::move(overrides));
    return test_support::user_error([&] { validate_experiment(c, registry); });
  };
  EXPECT_NE(refused({"data.symmetry.cube_pos=sideways"}).find("data.symmetry.cube_pos"),
            std::string::npos);
  EXPECT_NE(refused({"data.symmetry.cube_pos=sideways"}).find("position | quaternion"),
            std::string::npos);
  EXPECT_NE(refused({"data.obs_keys=[robot0_eef_pos, robot0_joint_pos]"})
                .find("no symmetry for data.obs_keys entry 'robot0_joint_pos'"),
            std::string::npos);
  EXPECT_NE(refused({"data.cameras=[agentview]"}).find("low-dim observations only"),
            std::string::npos);
  // With a task, the task declares its observations: data.symmetry is refused.
  EXPECT_NE(refused({"task={type: lift, variant: D1}"}).find("data.symmetry is for data-only"),
            std::string::npos);
}

}  // namespace
}  // namespace efflow
