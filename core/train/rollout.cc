#include "efflow/train/rollout.h"

#include <algorithm>
#include <atomic>
#include <chrono>
#include <exception>
#include <mutex>
#include <thread>

#include "efflow/policy/pose.h"
#include "efflow/runtime/decision_runtime.h"
#include "efflow/tensor/ops.h"
#include "efflow/tensor/threads.h"

namespace efflow {
namespace {

double percentile(std::vector<double> v, double q) {
  if (v.empty()) return 0;
  std::sort(v.begin(), v.end());
  const size_t i = std::min(v.size() - 1, static_cast<size_t>(q * static_cast<double>(v.size())));
  return v[i];
}

}  // namespace

std::string rollout_label(const RolloutResult& result) {
  const std::string nfe = "nfe" + std::to_string(result.nfe);
  return result.sampler.empty() ? nfe : result.sampler + "_" + nfe;
}

void parallel_episodes(int64_t count, int workers,
                       const std::function<std::shared_ptr<Task>()>& make_task,
                       const std::function<void(Task& task, int64_t index)>& work) {
  workers = static_cast<int>(std::clamp<int64_t>(workers, 1, std::max<int64_t>(count, 1)));
  std::atomic<int64_t> next{0};
  std::atomic<bool> failed{false};
  std::exception_ptr error;
  std::mutex error_mutex;
  auto loop = [&] {
    try {
      std::shared_ptr<Task> task;  // this worker's, made at its first episode
      for (int64_t i = next++; i < count && !failed; i = next++) {
        if (!task) task = make_task();
        work(*task, i);
      }
    } catch (...) {
      std::lock_guard<std::mutex> lock(error_mutex);
      if (!error) error = std::current_exception();
      failed = true;
    }
  };
  if (workers == 1) {
    loop();
  } else {
    std::vector<std::thread> threads;
    for (int w = 0; w < workers; ++w) threads.emplace_back(loop);
    for (std::thread& t : threads) t.join();
  }
  if (error) std::rethrow_exception(error);
}

std::vector<RolloutResult> run_rollouts(const Policy& policy,
                                        const std::vector<ObservationFeature>& features,
                                        const std::function<std::shared_ptr<Task>()>& make_task,
                                        const RolloutOptions& options) {
  if (options.episodes < 1) throw UserError("eval.episodes: expected >= 1");
  if (policy.shapes().action_dim != kPoseActionDim) {
    throw UserError("rollouts: the policy predicts " + std::to_string(policy.shapes().action_dim) +
                    "-D actions; simulated tasks are driven by the 10-D pose");
  }
  options.selection.check(policy.shapes().horizon);  // before any worker starts
  const int workers = std::max(1, options.workers);
  // Episode workers share the cores: each asks for cores / workers threads for its loops, so
  // that together they do not oversubscribe the machine (restored on return).
  struct ThreadShare {
    int saved = num_threads();
    explicit ThreadShare(int workers) {
      if (workers > 1) set_num_threads(std::max(1, saved / workers));
    }
    ~ThreadShare() { set_num_threads(saved); }
  } share(workers);
  std::vector<RolloutResult> results;
  // Cameras are rendered only for a policy that looks at them.
  const bool with_images = std::any_of(features.begin(), features.end(),
                                       [](const ObservationFeature& f) { return f.image; });
  for (int nfe : options.nfe) {
    RolloutResult result;
    result.nfe = nfe;
    result.episodes.resize(options.episodes);
    std::vector<std::vector<double>> decision_ms(options.episodes);
    std::mutex progress_mutex;
    int64_t finished = 0, succeeded = 0;
    parallel_episodes(options.episodes, workers, make_task, [&](Task& task, int64_t k) {
      const uint64_t seed = evaluation_episode_seed(options.seed, k);
      DecisionSpec spec{features, options.selection};
      spec.selection.nfe = nfe;
      DecisionRuntime runtime(policy, std::move(spec));
      // Each episode's sampling noise is its own stream: the outcome does not depend on which
      // worker ran it.
      runtime.reset(episode_sampling_seed(seed));
      task.reset(seed, options.variant);
      const int max_steps = options.max_steps > 0 ? options.max_steps : task.horizon();
      ObservationDict observation = task.observe(with_images);
      EpisodeOutcome& outcome = result.episodes[k];
      outcome.seed = seed;
      int steps = 0;
      bool success = false;
      double best_reward = 0;
      auto stopped = [&] { return options.stop && options.stop->load(); };
      while (steps < max_steps && !success && !stopped()) {
        const bool decides = runtime.decides_next();
        const auto start = std::chrono::steady_clock::now();
        const std::span<const double> action = runtime.act(observation);
        if (decides) {
          decision_ms[k].push_back(
              std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - start)
                  .count());
        }
        task.step(action);
        ++steps;
        success = task.success();
        const double reward = task.reward();
        if (steps == 1 || reward > best_reward) {
          best_reward = reward;
          outcome.best_errors = task.goal_errors();
        }
        observation = task.observe(with_images);
        if (options.on_step) options.on_step(k, task, success || steps >= max_steps);
      }
      outcome.success = success;
      outcome.steps = steps;
      outcome.best_reward = best_reward;
      outcome.final_errors = task.goal_errors();
      if (options.on_episode) {
        std::lock_guard<std::mutex> lock(progress_mutex);
        ++finished;
        succeeded += success ? 1 : 0;
        options.on_episode(finished, succeeded);
      }
    });
    if (options.stop && options.stop->load()) throw RolloutsStopped();
    std::vector<double> all_ms;
    int64_t successes = 0;
    double best_rewards = 0;
    for (int64_t k = 0; k < options.episodes; ++k) {
      all_ms.insert(all_ms.end(), decision_ms[k].begin(), decision_ms[k].end());
      successes += result.episodes[k].success ? 1 : 0;
      best_rewards += result.episodes[k].best_reward;
    }
    result.success_rate = static_cast<double>(successes) / static_cast<double>(options.episodes);
    result.score = best_rewards / static_cast<double>(options.episodes);
    double sum = 0;
    for (double m : all_ms) sum += m;
    result.decision_ms_mean = all_ms.empty() ? 0 : sum / static_cast<double>(all_ms.size());
    result.decision_ms_median = percentile(all_ms, 0.5);
    result.decision_ms_p99 = percentile(all_ms, 0.99);
    results.push_back(std::move(result));
  }
  return results;
}

}  // namespace efflow
