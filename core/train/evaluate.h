// Evaluation of a trained toy run: sample quality per NFE against fresh ground truth, the
// straightness of the sampling path, and (rotatable tasks) the equivariance of the sample
// distribution and generalisation to held-out observations. Writes each evaluation to
// RUN_DIR/evals/<checkpoint>_<nfes>_<size>.json and a copy to RUN_DIR/eval.json (the latest).
#pragma once

#include <optional>
#include <string>
#include <vector>

#include "efflow/config/config.h"
#include "efflow/registry/registry.h"
#include "efflow/runtime/bundle.h"
#include "efflow/train/experiment.h"
#include "efflow/train/rollout.h"

namespace efflow {

struct ToyEvalOptions {
  std::vector<int> nfe = {1, 2, 5, 10};
  int64_t samples = 4000;      // per NFE, split over the evaluation observations
  int projections = 128;       // sliced Wasserstein directions
  int velocity_nfe = 10;       // steps at which the velocity change and equivariance are measured
  int64_t conditions = 4;      // evaluation observations (conditional tasks)
  int64_t heldout = 4;         // held-out observations (tasks that have them)
  int equivariance_group = 8;  // rotations by multiples of 2 pi / N
  bool use_ema = true;
  uint64_t seed = 12345;
};

struct ToyEvalResult {
  std::string task, objective;
  std::vector<int> nfe;
  std::vector<double> sliced_wasserstein;
  double velocity_change = 0;
  std::optional<double> equivariance_sw;
  std::optional<std::vector<double>> heldout_sw;
  // Per held-out observation: degrees to the nearest training observation under C_N.
  std::vector<double> heldout_orbit_distance_deg;
  int64_t heldout_group_order = 0;
  int64_t parameters = 0;  // trainable scalars of the policy network
  double seconds = 0;
};

// The `eval:` section of a run's config.yaml as options (its defaults where absent).
EFFLOW_EXPORT ToyEvalOptions toy_eval_options(const std::string& run_dir);

// Loads RUN_DIR/config.yaml and checkpoints/final.h5, measures, writes RUN_DIR/evals/<name>
// (evaluation_file_name, checkpoint "final" or "final-raw") and RUN_DIR/eval.json (atomically).
// UserError naming the path for a missing or foreign run directory.
EFFLOW_EXPORT ToyEvalResult evaluate_toy_run(const std::string& run_dir, const Registry& registry,
                                             const ToyEvalOptions& options);
EFFLOW_EXPORT std::string toy_eval_json(const ToyEvalResult& result);

// Simulated tasks: rollouts of a policy from the run's `eval:` section (episodes, nfe, workers,
// candidates, every), at each of `options.nfe` with the policy's own sampler, then at each of
// `extra_nfe` with `extra_sampler` (eval.extra_sampler: DDIM for a DDPM-trained policy).
struct SimEvaluation {
  int64_t every = 0;  // training steps between evaluations; 0 = only at the end
  RolloutOptions options;
  std::shared_ptr<Sampler> extra_sampler;  // null: none
  std::string extra_sampler_type;
  std::string extra_sampler_label;  // PluginComponent::label(), for its errors
  std::vector<int> extra_nfe;
  // NFEs of at least `slow_nfe` (any sampler; 0 = none) are evaluated only every `slow_every`
  // training steps (0 = only at the end) and at the end: a DDPM chain of 100 costs ~100x a
  // one-step decision, so a sweep can afford it at a few evaluations, not at every one.
  int slow_nfe = 0;
  int64_t slow_every = 0;
  std::vector<ObservationFeature> features;
  std::function<std::shared_ptr<Task>()> make_task;
  // The velocity change along the sampling path (policy/metrics.h) at `velocity_nfe` steps of
  // the policy's own sampler (eval.velocity_nfe, or the first eval.nfe when larger), on fixed
  // observation windows of the training data, from noise of the evaluation seed: how straight the
  // learned paths are, beside the success rate.
  TensorDict velocity_observations;  // [K, To, ...] raw
  int velocity_nfe = 10;
  // The rollouts of every NFE (the policy's sampler, then the extra one), in that order. With
  // `step` (an evaluation during training, not the last) the slow NFEs run only when `step` is a
  // multiple of slow_every.
  EFFLOW_EXPORT std::vector<RolloutResult> run(const Policy& policy,
                                               std::optional<int64_t> step = std::nullopt) const;
  // Whether an evaluation at training step `step` (nullopt: the end) runs `nfe`.
  EFFLOW_EXPORT bool runs_nfe(int nfe, std::optional<int64_t> step) const;
  // NaN when velocity_nfe < 2 (one step has no change to measure) or there are no windows.
  EFFLOW_EXPORT double velocity_change(const Policy& policy) const;
};
// eval.nfe not empty, eval.slow_every a multiple of eval.every, and eval.slow_nfe leaving some
// NFE to run at every evaluation; UserError naming the key. Part of validate_experiment for
// simulated tasks.
EFFLOW_EXPORT void check_eval_schedule(const Config& config);
EFFLOW_EXPORT SimEvaluation sim_evaluation(const Config& config, const Experiment& experiment);
// {"<nfe>": success rate, ...} plus decision times: one metrics.jsonl entry.
EFFLOW_EXPORT std::string rollout_summary_text(const std::vector<RolloutResult>& results);
// "success nfe1 0.40, nfe3 0.55, ddim_nfe10 0.30": every result's success rate, for the
// progress and done lines of training ("" when there are none).
EFFLOW_EXPORT std::string rollout_success_summary(const std::vector<RolloutResult>& results);

// The name of the file in RUN_DIR/evals/ that keeps one evaluation, so that evaluations of
// other checkpoints, NFEs or episode counts never overwrite each other (RUN_DIR/eval.json is a
// copy of the latest): the checkpoint, the results' rollout labels with one sampler's NFEs
// joined ("nfe1-3", "ddim_nfe10"), `size` ("ep50"; toy runs "samples4000") and `other_seed`, the
// seed when it is not the run's eval.seed (--seed): "final_nfe1-3_ep50.json",
// "best_nfe1_ddim_nfe10-20_ep100_seed7.json".
EFFLOW_EXPORT std::string evaluation_file_name(const std::string& checkpoint,
                                               const std::vector<std::string>& labels,
                                               const std::string& size,
                                               std::optional<uint64_t> other_seed = std::nullopt);

struct SimEvalOverrides {
  std::string checkpoint = "final";  // best | final | latest
  int64_t episodes = 0;              // 0: the run's eval.episodes
  std::vector<int> nfe;              // empty: the run's eval.nfe (and its extra sampler's)
  // Sampler type used in place of the policy's own, with its default parameters ("" = the
  // policy's). Given with --nfe or alone; either drops the run's eval.extra_sampler.
  std::string sampler;
  std::optional<uint64_t> seed;
  int workers = 0;
  // MP4s of the first `videos` episodes of every NFE ("" = none), the camera views side by side
  // (`video_size` pixels each, labelled), named <label>_episode<k>_<success|failure>.mp4.
  std::string video_dir;
  int videos = 3;
  int video_size = 160;
  // A signal: the rollouts stop, nothing is written (eval.json and the videos stay as they
  // were) and evaluate_sim_run throws RolloutsStopped.
  const std::atomic<bool>* stop = nullptr;
};
// Loads RUN_DIR's config and checkpoint, runs the rollouts, writes RUN_DIR/evals/<name>
// (evaluation_file_name) and RUN_DIR/eval.json, each atomically, and returns the text. UserError
// naming the path for a missing run or checkpoint.
EFFLOW_EXPORT std::string evaluate_sim_run(const std::string& run_dir, const Registry& registry,
                                           const SimEvalOverrides& overrides);

// The policy bundle (runtime/bundle.h) of a simulated run's checkpoint (best, final or latest;
// the EMA weights when the run kept them): its components, weights, observation features and
// decision settings (eval.candidates, eval.reset_every, the executed window, and the first
// eval.nfe as the default NFE). UserError as evaluate_sim_run.
EFFLOW_EXPORT PolicyBundle export_sim_run(const std::string& run_dir, const Registry& registry,
                                          const std::string& checkpoint);

// A recording of `steps` control steps of the bundle acting in the run's task (evaluation
// episode 0, runtime seed 0), for checking an integration of the runtime: each step's inputs in
// the bundle's order, one line per step (%.9g, so float32 values read back exactly;
// runtime/examples/act_from_recording.c reads it), and the actions the runtime took (%.17g).
// Returns the two texts. UserError for a camera input (images are not recorded as text).
struct RuntimeRecording {
  std::string observations, actions;
};
EFFLOW_EXPORT RuntimeRecording record_runtime_episode(const std::string& run_dir,
                                                      const Registry& registry,
                                                      const PolicyBundle& bundle, int steps);

// The one-step diagnostics (diagnostics.h) of a simulated run's checkpoint (best, final or
// latest) on the held-out windows of its data file, at `nfe` (empty: the run's eval.nfe), as
// one JSON object. Writes nothing. UserError as evaluate_sim_run, or naming the data file when
// it holds no mask/valid demos.
EFFLOW_EXPORT std::string diagnose_sim_run(const std::string& run_dir, const Registry& registry,
                                           const std::string& checkpoint,
                                           const std::vector<int>& nfe);

}  // namespace efflow
