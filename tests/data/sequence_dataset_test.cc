// Sequence windows: the window starts of Diffusion Policy's SequenceSampler, edge padding by
// repeating a demo's first and last step, batches of every key (images cropped, channel first,
// scaled to [0, 1]), and clear errors for what does not fit.
#include "efflow/data/sequence_dataset.h"

#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <set>

namespace efflow::data {
namespace {

// A demo whose every value says where it came from: action i of step t of demo d is
// 100 d + t + 0.1 i; the eef position likewise; byte (y, x, c) of a 3x4 RGB "image" is
// image_byte(t, y, x, c).
uint8_t image_byte(int t, int y, int x, int c) {
  return static_cast<uint8_t>(40 * t + 12 * y + 3 * x + c);
}

Demo numbered_demo(int d, int length) {
  Demo demo;
  for (int t = 0; t < length; ++t) {
    std::vector<double> action(7);
    for (int i = 0; i < 7; ++i) action[i] = 100 * d + t + 0.1 * i;
    demo.actions.push_back(action);
    demo.rewards.push_back(0);
    demo.dones.push_back(t == length - 1);
    demo.states.push_back({static_cast<double>(t)});
    ObservationDict obs;
    obs["robot0_eef_pos"].shape = {3};
    obs["robot0_eef_pos"].f32 = {static_cast<float>(100 * d + t), 0.5f, -1.0f};
    obs["agentview_image"].shape = {3, 4, 3};
    for (int y = 0; y < 3; ++y)
      for (int x = 0; x < 4; ++x)
        for (int c = 0; c < 3; ++c) obs["agentview_image"].u8.push_back(image_byte(t, y, x, c));
    demo.obs.push_back(obs);
    demo.next_obs.push_back(obs);
  }
  return demo;
}

// Windows short enough for the 5- and 3-step demos: horizon 4, one step before, two after.
SequenceOptions short_windows(const std::string& mask) {
  SequenceOptions o;
  o.horizon = 4;
  o.pad_before = 1;
  o.pad_after = 2;
  o.mask = mask;
  return o;
}

class SequenceDatasetTest : public ::testing::Test {
 protected:
  void SetUp() override {
    // One file per test: CTest runs the tests of this fixture in parallel processes.
    const std::string test = ::testing::UnitTest::GetInstance()->current_test_info()->name();
    path_ =
        (std::filesystem::temp_directory_path() / ("efflow_sequence_" + test + ".hdf5")).string();
    RobomimicWriter writer(path_, R"({"env_name": "numbered"})");
    writer.add_demo(numbered_demo(0, 5));
    writer.add_demo(numbered_demo(1, 3));
    writer.finish(0.5);  // demo_0 train, demo_1 valid
  }
  void TearDown() override { std::filesystem::remove(path_); }
  std::string path_;
};

TEST(WindowStarts, MatchDiffusionPolicysSequenceSampler) {
  // create_indices(episode_ends=[5], sequence_length=4, pad_before=1, pad_after=2): starts
  // min_start = -1 .. max_start = 5 - 4 + 2 = 3.
  EXPECT_EQ(window_starts(5, short_windows("")), (std::vector<int64_t>{-1, 0, 1, 2, 3}));
  // The paper's horizons (To 2, Tp 16, Ta 8): a 100-step demo gives starts -1 .. 91.
  const std::vector<int64_t> paper = window_starts(100, SequenceOptions{});
  ASSERT_EQ(paper.size(), 93u);
  EXPECT_EQ(paper.front(), -1);
  EXPECT_EQ(paper.back(), 91);
  // Too short for any window.
  EXPECT_TRUE(window_starts(7, SequenceOptions{}).empty());
}

TEST_F(SequenceDatasetTest, WindowsRepeatTheFirstAndLastStepOutsideADemo) {
  RobomimicReader file(path_);
  const SequenceOptions o = short_windows("");
  const SequenceDataset data(file, {"actions", "obs/robot0_eef_pos", "obs/agentview_image"}, o);
  ASSERT_EQ(data.size(), 5 + 3);  // starts -1..3 and -1..1
  EXPECT_EQ(data.window(0), (std::pair<int, int64_t>{0, -1}));
  EXPECT_EQ(data.window(7), (std::pair<int, int64_t>{1, 1}));
  EXPECT_EQ(data.step_shape("actions"), (Shape{7}));
  EXPECT_EQ(data.step_shape("obs/agentview_image"), (Shape{3, 4, 3}));

  const std::vector<int64_t> pick{0, 7, 3};
  const TensorDict b = data.batch(pick);
  ASSERT_EQ(b.at("actions").shape(), (Shape{3, 4, 7}));
  ASSERT_EQ(b.at("obs/robot0_eef_pos").shape(), (Shape{3, 4, 3}));
  EXPECT_EQ(b.count("obs/agentview_image"), 0u);  // images come from image_batch()
  const float* a = b.at("actions").data<float>();
  auto action = [&](int k, int j, int i) { return a[(k * 4 + j) * 7 + i]; };
  // Window (demo 0, start -1): steps 0, 0, 1, 2.
  const float expect0[4] = {0, 0, 1, 2};
  // Window (demo 1, start 1): steps 1, 2, 2, 2 of demo 1.
  const float expect1[4] = {101, 102, 102, 102};
  // Window (demo 0, start 2): steps 2, 3, 4, 4.
  const float expect2[4] = {2, 3, 4, 4};
  for (int j = 0; j < 4; ++j) {
    EXPECT_FLOAT_EQ(action(0, j, 0), expect0[j]) << j;
    EXPECT_FLOAT_EQ(action(1, j, 0), expect1[j]) << j;
    EXPECT_FLOAT_EQ(action(2, j, 0), expect2[j]) << j;
    EXPECT_FLOAT_EQ(action(1, j, 6), expect1[j] + 0.6f) << j;
  }
  // Observations come from the same steps.
  const float* pos = b.at("obs/robot0_eef_pos").data<float>();
  EXPECT_FLOAT_EQ(pos[(1 * 4 + 3) * 3 + 0], 102);
  EXPECT_FLOAT_EQ(pos[(1 * 4 + 3) * 3 + 2], -1);
}

// Images: the first steps of each window, a crop of each, channel first, bytes scaled to
// [0, 1]; centred without a generator, at drawn offsets (every one of them) with one.
TEST_F(SequenceDatasetTest, ImageBatchesCropEachStepChannelFirst) {
  RobomimicReader file(path_);
  const SequenceDataset data(file, {"actions", "obs/agentview_image"}, short_windows(""));
  const std::vector<int64_t> pick{0, 3};  // (demo 0, start -1): steps 0, 0; (0, 2): steps 2, 3
  const int64_t demo_steps[2][2] = {{0, 0}, {2, 3}};
  const Tensor centred = data.image_batch("obs/agentview_image", pick, 2, 2, nullptr);
  ASSERT_EQ(centred.shape(), (Shape{2, 2, 3, 2, 2}));
  auto at = [](const Tensor& t, int k, int j, int c, int y, int x) {
    return t.data<float>()[(((k * 2 + j) * 3 + c) * 2 + y) * 2 + x];
  };
  // Centred in a 3x4 image: top (3 - 2) / 2 = 0, left (4 - 2) / 2 = 1.
  for (int k = 0; k < 2; ++k)
    for (int j = 0; j < 2; ++j)
      for (int c = 0; c < 3; ++c)
        for (int y = 0; y < 2; ++y)
          for (int x = 0; x < 2; ++x) {
            const int t = static_cast<int>(demo_steps[k][j]);
            EXPECT_FLOAT_EQ(at(centred, k, j, c, y, x), image_byte(t, y, x + 1, c) / 255.0f)
                << k << j << c << y << x;
          }
  Rng rng(3);
  std::set<std::pair<int, int>> offsets;
  for (int draw = 0; draw < 40; ++draw) {
    const Tensor random = data.image_batch("obs/agentview_image", pick, 2, 2, &rng);
    for (int k = 0; k < 2; ++k)
      for (int j = 0; j < 2; ++j) {
        // The patch's first byte tells its offset: 12 top + 3 left above the step's base.
        const int t = static_cast<int>(demo_steps[k][j]);
        const int first = static_cast<int>(std::lround(at(random, k, j, 0, 0, 0) * 255)) - 40 * t;
        const int top = first / 12, left = (first % 12) / 3;
        ASSERT_TRUE(top >= 0 && top <= 1 && left >= 0 && left <= 2) << first;
        offsets.insert({top, left});
        EXPECT_FLOAT_EQ(at(random, k, j, 2, 1, 1), image_byte(t, top + 1, left + 1, 2) / 255.0f);
      }
  }
  EXPECT_EQ(offsets.size(), 6u);  // every offset of a 2x2 patch in a 3x4 image
  EXPECT_THROW(data.image_batch("obs/agentview_image", pick, 2, 4, nullptr), UserError);
  EXPECT_THROW(data.image_batch("actions", pick, 2, 2, nullptr), UserError);
}

TEST_F(SequenceDatasetTest, MasksChooseTheDemos) {
  RobomimicReader file(path_);
  SequenceOptions o = short_windows("valid");
  const SequenceDataset valid(file, {"actions"}, o);
  EXPECT_EQ(valid.demos(), std::vector<std::string>{"demo_1"});
  EXPECT_EQ(valid.size(), 3);
  o.mask = "train";
  EXPECT_EQ(SequenceDataset(file, {"actions"}, o).demos(), std::vector<std::string>{"demo_0"});
}

TEST_F(SequenceDatasetTest, WhatDoesNotFitIsAUserErrorNamingIt) {
  RobomimicReader file(path_);
  SequenceOptions o;
  o.mask = "";
  try {
    SequenceDataset(file, {"actions", "obs/nope"}, o);
    FAIL() << "no error";
  } catch (const UserError& e) {
    EXPECT_NE(std::string(e.what()).find("data/demo_0 has no dataset 'obs/nope'"),
              std::string::npos)
        << e.what();
  }
  // Horizon 16 with padding 1 + 7 needs 8 steps; the demos have 5 and 3.
  try {
    SequenceDataset(file, {"actions"}, o);
    FAIL() << "no error";
  } catch (const UserError& e) {
    EXPECT_NE(std::string(e.what()).find("16 steps"), std::string::npos) << e.what();
  }
  o.horizon = 0;
  EXPECT_THROW(SequenceDataset(file, {"actions"}, o), UserError);
  o.horizon = 4;
  EXPECT_THROW(SequenceDataset(file, {}, o), UserError);
  const SequenceDataset data(file, {"actions"}, short_windows(""));
  EXPECT_THROW(data.step_shape("obs/robot0_eef_pos"), UserError);
}

}  // namespace
}  // namespace efflow::data
