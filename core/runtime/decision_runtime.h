// The runtime: what runs a trained policy in a control loop. Everything between the
// observations a robot (or a simulated task) gives at one control step and the action it
// applies at that step lives here, in one place: the observation history, the conversion of
// each key into the policy's features, the m candidates sampled in one batched call with
// candidate selection and its periodic random pick, the executed window and re-planning when
// it runs out, and the conversion of the 10-D pose back to the task's 7-D action. Rollouts
// during training, `efflow eval`, policy_bench and the C API (runtime/c_api.h) all act through
// it, so a bundle acts the same everywhere.
//
// Depends on: policy (Policy, candidate selection, observations, pose).
#pragma once

#include <cstdint>
#include <optional>
#include <span>
#include <string>
#include <vector>

#include "efflow/policy/candidate_selection.h"
#include "efflow/policy/observation.h"
#include "efflow/policy/policy.h"

namespace efflow {

// What a policy needs to act, beside its network: its observation features and its decision
// settings. Part of a policy bundle (runtime/bundle.h).
struct DecisionSpec {
  std::vector<ObservationFeature> features;
  CandidateSelectionOptions selection;  // m, reset_every, the windows, and the default NFE
};

class EFFLOW_EXPORT DecisionRuntime {
 public:
  // The task-space action: [x, y, z, axis-angle (3), gripper] from the policy's 10-D pose.
  static constexpr int64_t kActionDim = 7;

  // `policy` is borrowed (many runtimes may share one policy, one per thread). UserError for
  // selection windows that do not fit the policy's horizon or a policy whose actions are not
  // the 10-D pose.
  DecisionRuntime(const Policy& policy, DecisionSpec spec);

  // A new episode: forgets the history and the pending actions; the candidates' noise and the
  // random picks come from `seed` alone, so an episode is deterministic for a seed.
  void reset(uint64_t seed);
  // The NFE of the following decisions; UserError unless nfe >= 1.
  void set_nfe(int nfe);
  int nfe() const { return spec_.selection.nfe; }
  // True when the next act() samples a new prediction (its executed window has run out).
  bool decides_next() const { return next_ >= pending_; }
  // One control step: `observation` is what the robot sees now (every key of features(), raw);
  // returns the action to apply now, in the task's units (kActionDim values, valid until the
  // next call). UserError for act before reset, or a missing or mis-shaped observation
  // (nothing changes then). Values are the caller's to check (the C API refuses non-finite
  // ones).
  std::span<const double> act(const ObservationDict& observation);

  const std::vector<ObservationFeature>& features() const { return spec_.features; }
  const DecisionSpec& spec() const { return spec_; }
  const Policy& policy() const { return policy_; }
  // Executed steps per decision (Ta) and the observation history (To).
  int64_t chunk_length() const { return spec_.selection.execute; }
  int64_t obs_horizon() const { return policy_.shapes().obs_horizon; }

 private:
  const Policy& policy_;
  DecisionSpec spec_;
  std::optional<CandidateSelectionRuntime> selection_;
  // The last To observations in a ring, assigned in place (a dict of the same keys and sizes
  // is copied without allocating); `ordered_` points at them oldest first.
  std::vector<ObservationDict> ring_;
  std::vector<const ObservationDict*> ordered_;
  // The policy's observation history of the last decision, assigned in place at the next.
  TensorDict history_;
  int64_t seen_ = 0;
  std::vector<double> chunk_;  // the executed window in task units, [execute, kActionDim]
  int64_t next_ = 0, pending_ = 0;
};

}  // namespace efflow
