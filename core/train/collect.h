// Collecting scripted demonstrations: run a task's expert for episodes, keep the successful
// ones (in the order of their episode index, whatever the number of workers), and hand them
// to a sink such as RobomimicWriter. Also replay of a stored demo. These are rollouts (an
// expert or recorded actions driving a Task), so they live in train/ beside the policy's,
// on the same episode pool (parallel_episodes); data/ only reads and writes the files.
#pragma once

#include <atomic>
#include <functional>
#include <memory>
#include <string>

#include "efflow/data/robomimic.h"
#include "efflow/sim/task.h"

namespace efflow {

// Runs the expert from reset(seed, variant, rotation) until success (then stops) or the
// horizon. `success` tells which.
EFFLOW_EXPORT data::Demo record_expert_episode(Task& task, const std::string& variant,
                                               uint64_t seed, bool with_images, bool* success,
                                               double scene_rotation_rad = 0.0);

struct CollectOptions {
  std::string variant = "D0";
  int episodes = 10;  // successful episodes wanted
  uint64_t seed = 0;  // episode k uses seed * 1000003 + k
  bool with_images = false;
  int workers = 1;
  int max_attempts = 0;  // 0: 3 * episodes + 20
  // When set (a signal, Ctrl-C), no further attempt starts; those under way finish.
  const std::atomic<bool>* stop = nullptr;
};

// UserError naming the option ("--episodes must be at least 1 (got -5)") unless episodes is in
// [1, 100000], workers in [1, 1024] and max_attempts in [0, 1000000]. Callers check before
// they create anything.
EFFLOW_EXPORT void check_collect_options(const CollectOptions& options);

struct CollectStats {
  int kept = 0;
  int attempted = 0;
  bool stopped = false;  // by options.stop, before `episodes` demos were kept
};

// Checks `options` (check_collect_options), then: workers each own a task from `make_task`. `sink`
// receives kept demos in episode order and `progress(kept, attempted)` is called after every
// attempt taken in that order; both are called one at a time (from whichever worker finished the
// next attempt in order).
EFFLOW_EXPORT CollectStats collect_demos(const std::function<std::shared_ptr<Task>()>& make_task,
                                         const CollectOptions& options,
                                         const std::function<void(const data::Demo&)>& sink,
                                         const std::function<void(int, int)>& progress);

struct ReplayResult {
  bool success = false;
  int steps = 0;
  double max_state_error = 0;  // largest |replayed - stored| over all states
};

// Restores states[0] of `demo`, applies its actions and checks success at the end. A
// UserError the task raises for the file's rows (a state or action of the wrong size) names
// the file and demo.
// `on_step` (optional) is called after reset and after each step (e.g. to record video).
EFFLOW_EXPORT ReplayResult replay_demo(Task& task, const data::RobomimicReader& file,
                                       const std::string& demo,
                                       const std::function<void(const Task&)>& on_step = {});

}  // namespace efflow
