// Rollouts of a policy in a simulated task: the policy runtime (observation history, m batched
// candidates per decision with candidate selection, execute Ta steps, re-plan) driving Task
// episodes from fixed seeds, spread over worker threads (one Task each; the Policy is shared,
// read-only). Success rate per NFE and the time of each policy decision.
//
// Evaluation seeds are kEvalSeedBase + episode: disjoint from the demonstrations' seeds
// (efflow collect uses seed * 1000003 + k with small seeds and k < attempts).
#pragma once

#include <atomic>
#include <deque>
#include <functional>
#include <memory>
#include <stdexcept>
#include <string>
#include <vector>

#include "efflow/policy/candidate_selection.h"
#include "efflow/policy/policy.h"
#include "efflow/sim/task.h"
#include "efflow/train/data_source.h"

namespace efflow {

constexpr uint64_t kEvalSeedBase = 1'000'000'000ull;

// The task seed of episode k of the evaluation with seed `seed` (eval.seed), and the seed of
// that episode's sampling noise: one definition for rollouts, eval.json and the tools that play
// eval's episodes again (tests/runtime/c_api_rollouts.cc).
constexpr uint64_t evaluation_episode_seed(uint64_t seed, int64_t k) {
  return kEvalSeedBase + seed * 100003ull + static_cast<uint64_t>(k);
}
constexpr uint64_t episode_sampling_seed(uint64_t episode_seed) {
  return episode_seed ^ 0x9e3779b97f4a7c15ull;
}

struct RolloutOptions {
  std::string variant = "D1";
  int64_t episodes = 50;
  uint64_t seed = 0;  // episode k resets with kEvalSeedBase + seed * 100003 + k
  std::vector<int> nfe = {1};
  int workers = 1;
  CandidateSelectionOptions selection;  // candidates, reset_every, windows (nfe set per run)
  int max_steps = 0;                    // 0: the task's horizon
  // Called after every step of episode `episode` (for videos); from the worker's thread.
  std::function<void(int64_t episode, const Task& task, bool done)> on_step;
  // Called after each finished episode with the episodes finished so far and their successes
  // (for a progress bar); one call at a time, from whichever worker finished.
  std::function<void(int64_t finished, int64_t successes)> on_episode;
  // When set (a signal), the episodes stop at their next step and run_rollouts throws
  // RolloutsStopped: no partial success rate is ever reported.
  const std::atomic<bool>* stop = nullptr;
};

// Thrown by run_rollouts when options.stop was set.
class EFFLOW_EXPORT RolloutsStopped : public std::runtime_error {
 public:
  RolloutsStopped() : std::runtime_error("rollouts stopped by a signal") {}
};

struct EpisodeOutcome {
  uint64_t seed = 0;
  bool success = false;
  int steps = 0;
  // The highest task reward after any step of the episode (Task::reward: push_t's is
  // clip(coverage / 0.95), a binary task's is its success).
  double best_reward = 0;
  // Task::goal_errors after the episode's last step, and after the first step that reached
  // best_reward (empty for tasks without them).
  std::vector<std::pair<std::string, double>> final_errors, best_errors;
};

struct RolloutResult {
  int nfe = 1;
  // Type of the sampler when it is not the policy's own (an evaluation's extra sampler, or
  // efflow eval --sampler); empty for the policy's own.
  std::string sampler;
  double success_rate = 0;
  // The mean over episodes of each one's best reward: Diffusion Policy's "mean score". For a
  // task whose reward is its success it equals success_rate; for push_t it says how close the
  // episodes that fail came (a policy that always covers 86% of the goal scores 0.9 and succeeds
  // 0.00).
  double score = 0;
  double decision_ms_mean = 0, decision_ms_median = 0, decision_ms_p99 = 0;
  std::vector<EpisodeOutcome> episodes;
};

// "nfe5" for the policy's own sampler, "ddim_nfe10" for another: the key suffix of the
// result in metrics.jsonl and the name of its column in tables.
EFFLOW_EXPORT std::string rollout_label(const RolloutResult& result);

// `features` says how each observation key of the policy is made from Task::observe (the data
// source's conversion). UserError for options out of range.
EFFLOW_EXPORT std::vector<RolloutResult> run_rollouts(
    const Policy& policy, const std::vector<ObservationFeature>& features,
    const std::function<std::shared_ptr<Task>()>& make_task, const RolloutOptions& options);

// Runs `count` episodes on `workers` threads: work(task, index), where each worker drives its own
// Task from `make_task` (made at its first episode; a Bullet world is not shared between
// threads, and work resets it per episode). The first exception is rethrown after all threads
// stop. The one pool for episode workers (evaluation, collection, benchmarks).
EFFLOW_EXPORT void parallel_episodes(int64_t count, int workers,
                                     const std::function<std::shared_ptr<Task>()>& make_task,
                                     const std::function<void(Task& task, int64_t index)>& work);

}  // namespace efflow
