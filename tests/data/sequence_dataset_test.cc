// Sequence windows: the window starts of Diffusion Policy's SequenceSampler, edge padding by
// repeating a demo's first and last step, batches of every key (images scaled to [0, 1]), and
// clear errors for what does not fit.
#include "efflow/data/sequence_dataset.h"

#include <gtest/gtest.h>

#include <filesystem>

namespace efflow::data {
namespace {

// A demo whose every value says where it came from: action i of step t of demo d is
// 100 d + t + 0.1 i; the eef position likewise; a 1x2 "image" holds bytes t and 255.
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
    obs["agentview_image"].shape = {1, 2, 3};
    obs["agentview_image"].u8 = {static_cast<uint8_t>(t), 0, 0, 255, 255, 255};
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
  EXPECT_EQ(data.step_shape("obs/agentview_image"), (Shape{1, 2, 3}));

  const std::vector<int64_t> pick{0, 7, 3};
  const TensorDict b = data.batch(pick);
  ASSERT_EQ(b.at("actions").shape(), (Shape{3, 4, 7}));
  ASSERT_EQ(b.at("obs/robot0_eef_pos").shape(), (Shape{3, 4, 3}));
  ASSERT_EQ(b.at("obs/agentview_image").shape(), (Shape{3, 4, 1, 2, 3}));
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
  // Observations come from the same steps; image bytes are scaled to [0, 1].
  const float* pos = b.at("obs/robot0_eef_pos").data<float>();
  EXPECT_FLOAT_EQ(pos[(1 * 4 + 3) * 3 + 0], 102);
  EXPECT_FLOAT_EQ(pos[(1 * 4 + 3) * 3 + 2], -1);
  const float* image = b.at("obs/agentview_image").data<float>();
  EXPECT_FLOAT_EQ(image[(2 * 4 + 1) * 6 + 0], 3 / 255.0f);
  EXPECT_FLOAT_EQ(image[(2 * 4 + 1) * 6 + 5], 1.0f);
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
