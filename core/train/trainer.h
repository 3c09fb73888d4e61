// The trainer: AdamW (PyTorch semantics) with a cosine schedule and linear warm-up (over
// train.steps, or the longer train.schedule_steps), EMA of the weights (evaluation uses them),
// optional global-norm clipping, progress on the terminal, metrics.jsonl and HDF5 checkpoints
// in the run directory.
//
// A run directory holds: config.yaml (the resolved config, every default written out:
// `efflow train config.yaml` repeats the run), metrics.jsonl (one JSON object per logged step;
// simulated tasks also one per evaluation with the rollouts' success rates, and one with the
// validation loss on the dataset's mask/valid windows, diagnostics.h), checkpoints/latest.h5
// (groups model, ema, optimizer; attribute step) and checkpoints/final.h5 at the end.
#pragma once

#include <atomic>
#include <string>

#include "efflow/config/config.h"
#include "efflow/policy/policy.h"
#include "efflow/registry/registry.h"

namespace efflow {

struct TrainOutcome {
  std::string run_dir;
  int64_t steps = 0;
  double seconds = 0;
  double final_loss = 0;  // mean over the last logging window
  // Simulated tasks: success rate at the first evaluated NFE, last and best evaluation.
  double last_success_rate = -1, best_success_rate = -1;
  // Stopped by TrainOptions::stop before the last step: checkpoints/latest.h5 holds the step
  // reached (steps), and --resume continues exactly; there is no final.h5.
  bool interrupted = false;
};

struct TrainOptions {
  // Continue the run in `run_dir` from checkpoints/latest.h5 (from the start when it has none):
  // the final weights are bit-identical to an uninterrupted run's. Refused, naming the key,
  // when `config` differs from the run's config.yaml.
  bool resume = false;
  // Checked before every step (and after each evaluation): once true, the trainer writes
  // checkpoints/latest.h5 at the step reached and returns with interrupted set (a signal
  // handler sets it: Ctrl-C, or Slurm's SIGTERM before the time limit).
  const std::atomic<bool>* stop = nullptr;
};

// The train section's checks across keys (train.data_parallel at most the batch,
// train.schedule_steps 0 or at least train.steps): UserError naming the key. Part of
// validate_experiment, so `efflow config` and `sweep --dry-run` refuse what train would.
EFFLOW_EXPORT void check_train_options(const Config& config);

// Trains the experiment into `run_dir` (created; must not exist or be empty unless resuming;
// empty: a new default_run_dir, claimed once the experiment has been built). A fresh run that
// fails before its first checkpoint removes what it created. TrainOutcome::run_dir names the
// directory. The config must have passed validate_experiment().
EFFLOW_EXPORT TrainOutcome train_experiment(const Config& config, const Registry& registry,
                                            const std::string& run_dir,
                                            const TrainOptions& options = {});

// A new, empty run directory runs/<name>/<YYYYmmdd-HHMMSS>[-N], created here so that runs
// started in the same second by several processes never share one.
EFFLOW_EXPORT std::string default_run_dir(const Config& config);

// The hash of a config (FNV-1a of its YAML, as composed: defaults left out stay out): checkpoints
// carry their run's as given and resolved, sweep manifests their jobs' as given.
EFFLOW_EXPORT std::string config_hash(const Config& config);

// Loads a checkpoint's weights into `network` for evaluation: the EMA copy when `use_ema` and
// the checkpoint has one, the trained weights otherwise; then eval mode. UserError naming the
// file for a missing file, a checkpoint of another network, one trained with a config other
// than `config` (the run's config.yaml edited after training), or non-finite weights.
// Checkpoints carry the hash of the config as given and of its resolved form
// (resolved_experiment_config): a run's config.yaml, which lists the defaults, matches by the
// latter, and that of a run written before it did by the former.
EFFLOW_EXPORT void load_policy_weights(const std::string& checkpoint, const Config& config,
                                       const Registry& registry, PolicyNetwork& network,
                                       bool use_ema = true);

// Paths inside a run directory.
EFFLOW_EXPORT std::string run_config_path(const std::string& run_dir);
EFFLOW_EXPORT std::string run_checkpoint_path(const std::string& run_dir, const std::string& tag);

}  // namespace efflow
