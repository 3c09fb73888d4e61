// The rasteriser renders 84x84 frames fast. A speed bound, so it runs in Release only (label
// speed; tests/CMakeLists.txt).
#include <gtest/gtest.h>

#include <chrono>
#include <cstdio>

#include "plugins/tasks/stack/stack_task.h"

namespace efflow::sim {
namespace {

TEST(Renderer, RendersManyFramesPerSecond) {
  tasks::StackTask task;
  task.reset(0, "D0", 0.0);
  const int frames = 300;
  const auto start = std::chrono::steady_clock::now();
  for (int i = 0; i < frames; ++i) task.render("agentview", 84, 84);
  const double s = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  std::printf("agentview 84x84: %.0f frames/s\n", frames / s);
  // Lenient (shared CI machines); sim_bench measures the real rate.
  EXPECT_GT(frames / s, 100.0);
}

}  // namespace
}  // namespace efflow::sim
