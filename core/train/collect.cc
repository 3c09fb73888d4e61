#include "efflow/train/collect.h"

#include <algorithm>
#include <atomic>
#include <cmath>
#include <map>
#include <mutex>

#include "efflow/base/error.h"
#include "efflow/train/rollout.h"

namespace efflow {

using data::Array;
using data::Demo;
using data::RobomimicReader;

Demo record_expert_episode(Task& task, const std::string& variant, uint64_t seed, bool with_images,
                           bool* success, double scene_rotation_rad) {
  task.reset(seed, variant, scene_rotation_rad);
  // The expert's randomness is its own stream, derived from the episode seed.
  std::unique_ptr<Expert> expert = task.make_expert(seed ^ 0x5eedf00dull);
  Demo demo;
  demo.episode_seed = seed;
  bool ok = false;
  ObservationDict obs = task.observe(with_images);
  for (int t = 0; t < task.horizon(); ++t) {
    demo.states.push_back(task.get_state());
    std::vector<double> action = expert->act(task);
    task.step(action);
    ok = task.success();
    ObservationDict next = task.observe(with_images);
    demo.obs.push_back(std::move(obs));
    demo.actions.push_back(std::move(action));
    demo.rewards.push_back(task.reward());
    demo.dones.push_back(ok ? 1 : 0);
    demo.next_obs.push_back(next);
    obs = std::move(next);
    if (ok) break;
  }
  if (success) *success = ok;
  return demo;
}

void check_collect_options(const CollectOptions& options) {
  const auto in_range = [](const char* option, int value, int minimum, int maximum) {
    if (value < minimum)
      throw UserError(std::string(option) + " must be at least " + std::to_string(minimum) +
                      " (got " + std::to_string(value) + ")");
    if (value > maximum)
      throw UserError(std::string(option) + " must be at most " + std::to_string(maximum) +
                      " (got " + std::to_string(value) + ")");
  };
  // The upper bounds keep 3 * episodes + 20 attempts and the worker threads within reason
  // (and an int); the same as the CLI's other count options.
  in_range("--episodes", options.episodes, 1, 100000);
  in_range("--workers", options.workers, 1, 1024);
  in_range("max_attempts", options.max_attempts, 0, 1000000);
}

CollectStats collect_demos(const std::function<std::shared_ptr<Task>()>& make_task,
                           const CollectOptions& options,
                           const std::function<void(const Demo&)>& sink,
                           const std::function<void(int, int)>& progress) {
  check_collect_options(options);
  const int workers = options.workers;
  const int max_attempts =
      options.max_attempts > 0 ? options.max_attempts : 3 * options.episodes + 20;
  // Attempts finish out of order; they are handed on in index order, so the file does not
  // depend on the number of workers. Attempts past the last one needed are skipped.
  std::mutex mutex;
  std::map<int, std::pair<bool, Demo>> finished;  // attempt index -> (success, demo)
  int next_to_emit = 0;
  std::atomic<bool> enough{false};
  CollectStats stats;
  const auto stopped = [&] { return options.stop && options.stop->load(); };
  parallel_episodes(max_attempts, workers, make_task, [&](Task& task, int64_t index) {
    if (enough || stopped()) return;
    const int k = static_cast<int>(index);
    bool ok = false;
    Demo demo = record_expert_episode(task, options.variant, options.seed * 1000003ull + k,
                                      options.with_images, &ok);
    std::lock_guard<std::mutex> lock(mutex);
    finished.emplace(k, std::make_pair(ok, ok ? std::move(demo) : Demo{}));
    for (auto it = finished.find(next_to_emit); it != finished.end() && !enough;
         it = finished.find(next_to_emit)) {
      auto node = finished.extract(it);
      ++next_to_emit;
      ++stats.attempted;
      if (node.mapped().first) {
        sink(node.mapped().second);
        ++stats.kept;
      }
      if (progress) progress(stats.kept, stats.attempted);
      if (stats.kept == options.episodes) enough = true;
    }
  });
  // A signal after the last wanted demo was kept stops nothing.
  stats.stopped = stats.kept < options.episodes && stopped();
  return stats;
}

ReplayResult replay_demo(Task& task, const RobomimicReader& file, const std::string& demo,
                         const std::function<void(const Task&)>& on_step) {
  const Array states = file.read(demo, "states");
  const Array actions = file.read(demo, "actions");
  if (states.rows() == 0 || states.rows() != actions.rows())
    throw UserError("'" + file.path() + "' " + demo + ": states and actions must have the same " +
                    "non-zero number of rows");
  ReplayResult result;
  const int64_t state_size = states.row_size(), action_size = actions.row_size();
  const auto in_file = [&](const std::string& key, const auto& body) {
    try {
      body();
    } catch (const UserError& e) {
      // The task knows what size it wants, the file where the rows came from.
      throw UserError("'" + file.path() + "': data/" + demo + "/" + key + ": " + e.what());
    }
  };
  in_file("states",
          [&] { task.set_state(std::span<const double>(states.values.data(), state_size)); });
  if (on_step) on_step(task);
  for (int64_t t = 0; t < actions.rows(); ++t) {
    const std::vector<double> now = task.get_state();
    for (int64_t i = 0; i < state_size; ++i)
      result.max_state_error =
          std::max(result.max_state_error, std::abs(now[i] - states.values[t * state_size + i]));
    in_file("actions", [&] {
      task.step(std::span<const double>(actions.values.data() + t * action_size, action_size));
    });
    if (on_step) on_step(task);
    ++result.steps;
  }
  result.success = task.success();
  return result;
}

}  // namespace efflow
