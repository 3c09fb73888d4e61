// Lift: the scripted expert succeeds, rotated resets rotate the scene, replay is exact.
#include <gtest/gtest.h>

#include "plugins/tasks/square/square_task.h"
#include "tests/sim/task_test_util.h"

namespace efflow::sim {
namespace {

TEST(SquareTask, ExpertSucceedsOnBothVariants) {
  tasks::SquareTask task;
  for (const std::string variant : {"D0", "D1"})
    for (uint64_t seed = 0; seed < 3; ++seed) {
      const testing::EpisodeResult r = testing::run_expert(task, seed, variant);
      EXPECT_TRUE(r.success) << variant << " seed " << seed << " steps " << r.steps;
    }
}

TEST(SquareTask, RotatedResetRotatesTheScene) {
  tasks::SquareTask task;
  testing::expect_rotated_reset(task, "D1", 1.1);
}

TEST(SquareTask, ReplayFromTheInitialStateIsExact) {
  tasks::SquareTask task;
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

TEST(SquareTask, UnknownVariantIsAUserError) {
  tasks::SquareTask task;
  EXPECT_THROW(task.reset(0, "D7", 0.0), UserError);
}

}  // namespace
}  // namespace efflow::sim
