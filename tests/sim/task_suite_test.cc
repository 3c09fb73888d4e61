// Every Bullet task: the scripted expert succeeds and is randomised by its seed, rotated resets
// rotate the scene (objects and the bird's-eye view), every observation has a declared symmetry
// that a rotated reset obeys, replay from the initial state is exact, a demo survives the
// robomimic HDF5 round trip and replays from the file, and an unknown variant is a user error. One
// typed test suite so that a new task is one line in TaskTypes.
#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>

#include "efflow/data/robomimic.h"
#include "efflow/train/collect.h"
#include "plugins/tasks/lift/lift_task.h"
#include "plugins/tasks/pick_place/pick_place_task.h"
#include "plugins/tasks/push_t/push_t_task.h"
#include "plugins/tasks/square/square_task.h"
#include "plugins/tasks/stack/stack_task.h"
#include "plugins/tasks/stack_three/stack_three_task.h"
#include "tests/sim/task_test_util.h"

namespace efflow::sim {
namespace {

template <class T>
class TaskSuite : public ::testing::Test {};

using TaskTypes = ::testing::Types<tasks::LiftTask, tasks::StackTask, tasks::StackThreeTask,
                                   tasks::SquareTask, tasks::PickPlaceTask, tasks::PushTTask>;
TYPED_TEST_SUITE(TaskSuite, TaskTypes);

TYPED_TEST(TaskSuite, ExpertSucceedsOnBothVariants) {
  TypeParam task;
  for (const std::string variant : {"D0", "D1"})
    for (uint64_t seed = 0; seed < 3; ++seed) {
      const testing::EpisodeResult r = testing::run_expert(task, seed, variant);
      EXPECT_TRUE(r.success) << task.name() << " " << variant << " seed " << seed << " steps "
                             << r.steps;
    }
}

// Demonstrations are multimodal: from the same initial state, two expert seeds take visibly
// different paths (grasp, heights, speeds, pushes), and both succeed. Measured: the commanded
// positions differ by 5-19 cm at some step; a deterministic expert would give 0.
TYPED_TEST(TaskSuite, ExpertSeedsGiveDifferentDemonstrations) {
  TypeParam task;
  const testing::EpisodeResult a = testing::run_expert(task, 4, "D0", 0.0, 11);
  const testing::EpisodeResult b = testing::run_expert(task, 4, "D0", 0.0, 12);
  EXPECT_TRUE(a.success && b.success);
  double largest = 0;  // largest difference of commanded tool positions, same step
  for (size_t t = 0; t < std::min(a.actions.size(), b.actions.size()); ++t)
    for (int i = 0; i < 3; ++i)
      largest = std::max(largest, std::abs(a.actions[t][i] - b.actions[t][i]));
  EXPECT_GT(largest, 0.02) << task.name();
}

TYPED_TEST(TaskSuite, RotatedResetRotatesTheScene) {
  TypeParam task;
  testing::expect_rotated_reset(task, "D1", 1.1);
}

TYPED_TEST(TaskSuite, EveryObservationHasADeclaredSymmetryOfItsShape) {
  TypeParam task;
  testing::expect_declared_symmetries(task, "D1");
}

// A quarter turn and a general angle; both variants, one seed (resets are cheap, episodes are
// not run).
TYPED_TEST(TaskSuite, RotatedResetTurnsEachObservationAsItsSymmetrySays) {
  TypeParam task;
  for (const std::string variant : {"D0", "D1"})
    for (const double angle : {M_PI / 2, 1.1})
      testing::expect_observations_turn_as_declared(task, variant, angle);
}

TYPED_TEST(TaskSuite, BirdviewOfARotatedResetIsTheRotatedImage) {
  TypeParam task;
  // A quarter turn maps pixel centres onto pixel centres: only rasterisation ties on triangle
  // edges may differ (measured: none). A general angle resamples, so pixels along edges may
  // differ (measured: 2-8% of the foreground at 168 x 168).
  for (const auto& [angle, edge_fraction] : {std::pair{M_PI / 2, 0.01}, std::pair{1.1, 0.12}}) {
    const testing::BirdviewComparison r = testing::compare_rotated_birdview(task, "D1", angle);
    SCOPED_TRACE(task.name() + " angle " + std::to_string(angle));
    EXPECT_GT(r.foreground, 30);
    EXPECT_LE(r.differ, edge_fraction * r.foreground);
    EXPECT_GT(r.differ_unturned, 3 * r.differ + 20);
  }
}

TYPED_TEST(TaskSuite, ReplayFromTheInitialStateIsExact) {
  TypeParam task;
  const testing::EpisodeResult r = testing::run_expert(task, 3, "D0");
  const std::vector<double> final_state = task.get_state();
  task.reset(3, "D0", 0.0);
  const std::vector<double> initial = task.get_state();
  task.reset(99, "D1", 0.5);  // something else in between
  task.set_state(initial);
  for (const auto& a : r.actions) task.step(a);
  EXPECT_EQ(task.get_state(), final_state);
  EXPECT_EQ(task.success(), r.success);
}

TYPED_TEST(TaskSuite, DemoSurvivesTheHdf5RoundTripAndReplaysFromTheFile) {
  TypeParam task;
  bool success = false;
  const data::Demo demo = record_expert_episode(task, "D1", 11, false, &success);
  ASSERT_TRUE(success);
  const std::string path =
      (std::filesystem::temp_directory_path() / ("efflow_suite_" + task.name() + ".hdf5")).string();
  {
    data::RobomimicWriter writer(path, "{\"env_name\": \"" + task.name() + "\"}");
    writer.add_demo(demo);
    writer.finish();
  }
  const data::RobomimicReader reader(path);
  ASSERT_EQ(reader.demo_names(), std::vector<std::string>{"demo_0"});
  EXPECT_EQ(reader.num_samples("demo_0"), demo.size());
  const data::Array actions = reader.read("demo_0", "actions");
  ASSERT_EQ(actions.shape, (std::vector<int64_t>{demo.size(), 7}));
  for (int64_t t = 0; t < demo.size(); ++t)
    for (int i = 0; i < 7; ++i) ASSERT_EQ(actions.values[t * 7 + i], demo.actions[t][i]);
  // Every low-dim observation comes back with its shape and values.
  for (const auto& [key, first] : demo.obs[0]) {
    const data::Array a = reader.read("demo_0", "obs/" + key);
    std::vector<int64_t> shape{demo.size()};
    shape.insert(shape.end(), first.shape.begin(), first.shape.end());
    EXPECT_EQ(a.shape, shape) << key;
    const size_t last = static_cast<size_t>(demo.size() - 1) * first.f32.size();
    EXPECT_EQ(static_cast<float>(a.values[last]), demo.obs.back().at(key).f32[0]) << key;
  }
  const ReplayResult r = replay_demo(task, reader, "demo_0");
  EXPECT_TRUE(r.success);
  EXPECT_EQ(r.max_state_error, 0.0);
  std::filesystem::remove(path);
}

TYPED_TEST(TaskSuite, UnknownVariantIsAUserError) {
  TypeParam task;
  EXPECT_THROW(task.reset(0, "D7", 0.0), UserError);
}

// The tool yaw the expert commands when it first closes the gripper: which grasp it took.
double grasp_yaw(Task& task, uint64_t reset_seed, uint64_t expert_seed) {
  task.reset(reset_seed, "D1", 0.0);
  std::unique_ptr<Expert> expert = task.make_expert(expert_seed);
  const double open = expert->act(task)[6];
  for (int t = 0; t < task.horizon(); ++t) {
    const std::vector<double> a = expert->act(task);
    if (a[6] != open) {
      const Eigen::Vector3d axis_angle(a[3], a[4], a[5]);
      const double angle = axis_angle.norm();
      const Eigen::Matrix3d r =
          angle > 0 ? Eigen::AngleAxisd(angle, axis_angle / angle).toRotationMatrix()
                    : Eigen::Matrix3d::Identity();
      return std::atan2(r(1, 0), r(0, 0));
    }
    task.step(a);
  }
  ADD_FAILURE() << task.name() << ": the expert never closed the gripper";
  return 0;
}

// expert_modes: single takes the same grasp for every expert seed from one initial state;
// both (the default) takes one of two grasps a quarter turn apart. Measured on stack D1: the
// default's grasp yaws over 8 expert seeds spread by pi/2, single's by 1e-6 (the command
// reaches its target within the expert's tolerance).
TEST(ExpertModes, SingleTakesOneGraspWhereBothTakeTwo) {
  auto spread = [](Task& task) {
    std::vector<double> yaws;
    for (uint64_t seed = 1; seed <= 8; ++seed) yaws.push_back(grasp_yaw(task, 3, 100 + seed));
    double largest = 0;
    for (double a : yaws)
      for (double b : yaws) {
        largest = std::max(largest, std::abs(std::remainder(a - b, 2 * M_PI)));
      }
    return largest;
  };
  tasks::StackTask both, single(ExpertModes::kSingle);
  EXPECT_EQ(both.expert_modes(), ExpertModes::kBoth);
  EXPECT_GT(spread(both), 1.3);
  EXPECT_LT(spread(single), 1e-3);
}

}  // namespace
}  // namespace efflow::sim
