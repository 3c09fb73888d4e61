// One-step diagnostics: how good a flow policy's NFE-1 sample is, measured on held-out
// demonstration windows (mask/valid) without rollouts, so that a run shows early whether one
// Euler step will work (issue 28, benchmarks/results/one_step.md). The same windows give the
// validation loss (the objective's loss terms on them), which training logs at every
// evaluation.
//
// All errors are mean squared errors per action element in the policy's normalised action
// space (the space the field is trained in, so they mean the same for every task), against the
// held-out window's own demonstrated actions x1:
//   per t bin:  the one-step estimate D = x_t + (1 - t) v(x_t, t) from x_t = t x1 + (1 - t) x0
//               (at t = eps it is the NFE-1 sample but for the Euler sampler's step, which
//               is 1 rather than 1 - eps, as in the reference), split into
//                 bias      |E_x0[D] - x1|^2     (what no amount of noise averaging removes;
//                                                 for a multimodal window it includes the
//                                                 distance of the modes' average to the one
//                                                 demonstrated)
//                 variance  E_x0 |D - E_x0[D]|^2 (how much the estimate moves with the noise);
//               bias + variance is the estimate's MSE.
//   per NFE:    the policy's sample from fresh noise (its own sampler): its MSE to x1, its spread
//               across noise draws (the variance term above), and, for the 10-D pose actions of
//               the simulated tasks, the gripper error: the share of predicted steps whose
//               gripper command has the other sign than the demonstration's.
// The same windows and the same noise are used at every measurement (its own generator), so
// curves over training steps compare like with like, and measuring never moves the trainer's
// random stream (exact resume).
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "efflow/policy/policy.h"
#include "efflow/train/data_source.h"

namespace efflow {

struct OneStepProbeOptions {
  int64_t windows = 32;  // held-out windows, spread evenly over the held-out rows
  int64_t draws = 8;     // noise draws per window
  std::vector<double> times = {0.01, 0.1, 0.3, 0.5, 0.7, 0.9};
  std::vector<int> nfe = {1, 3};
  uint64_t seed = 0;
};

struct OneStepTimeError {
  double t = 0, bias = 0, variance = 0;
};
struct OneStepSampleError {
  int nfe = 0;
  double error = 0, spread = 0;
  double gripper_error = -1;  // -1: the actions have no gripper command
};
struct OneStepDiagnostics {
  std::vector<OneStepTimeError> per_time;
  std::vector<OneStepSampleError> per_nfe;
};
// The objective's loss on the held-out windows: its total and its named terms (the same names as
// the training loss lines of metrics.jsonl).
struct ValidationLoss {
  double total = 0;
  std::vector<std::pair<std::string, double>> terms;
};

class EFFLOW_EXPORT OneStepProbe {
 public:
  // Takes its windows from `held_out` now; UserError when it has no rows.
  OneStepProbe(const DataSource& held_out, OneStepProbeOptions options = {});
  // Without gradient; the policy's normalisers must be fitted.
  OneStepDiagnostics measure(const Policy& policy) const;
  // The objective's loss on the windows (each `draws` times) without gradient, at `progress`
  // (objectives whose weighting changes over training: FABO's lambda), from noise of a generator
  // of its own seeded alike at every call: the validation loss, comparable across steps and
  // with no draw from the trainer's stream.
  ValidationLoss validation_loss(const Policy& policy, const TrainingProgress& progress) const;
  int64_t windows() const { return windows_; }

 private:
  OneStepProbeOptions options_;
  int64_t windows_ = 0;
  TrainingRows rows_;            // the windows, raw
  std::vector<int64_t> repeat_;  // row -> window: each window `draws` times, adjacent
  TensorDict repeated_;          // the windows' observations by repeat_: [windows * draws, ...]
};

// {"t": {"0.01": {"bias": .., "variance": ..}, ..}, "nfe": {"1": {"error": .., "spread": ..,
// "gripper_error": ..}, ..}}: one metrics.jsonl entry.
EFFLOW_EXPORT std::string one_step_diagnostics_json(const OneStepDiagnostics& d);
// "1-step mse 0.0123 (t=eps), NFE1 0.0234, NFE3 0.0156": for progress lines.
EFFLOW_EXPORT std::string one_step_diagnostics_summary(const OneStepDiagnostics& d);
// {"loss": total, "<term>": value, ...}: the "validation" entry of a metrics.jsonl line.
EFFLOW_EXPORT std::string validation_loss_json(const ValidationLoss& v);

}  // namespace efflow
