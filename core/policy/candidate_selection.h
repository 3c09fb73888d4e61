// Temporal consistency at run time (paper, "Temporal Consistency"; reference code): each
// decision samples m candidate action sequences in one batched call and executes the one
// whose beginning best continues the previous prediction, with a random candidate on the first
// call and every k-th call after it so the policy can leave a mode. Candidates are compared in
// raw (un-normalised) units: steps [overlap_from, overlap_from + overlap) of the previous
// prediction against steps [0, overlap) of each candidate, by the Frobenius norm.
#pragma once

#include <cstdint>

#include "efflow/policy/policy.h"

namespace efflow {

struct EFFLOW_EXPORT CandidateSelectionOptions {
  int64_t candidates = 5;    // m
  int64_t reset_every = 10;  // k: calls 0, k, 2k, ... pick a random candidate
  int64_t overlap_from = 8;  // previous prediction's steps compared start here
  int64_t overlap = 8;       // number of steps compared
  int64_t execute_from = 1;  // executed steps [execute_from, execute_from + execute)
  int64_t execute = 8;
  int nfe = 1;
  // These come from configs: UserError naming the option ("overlap: ...") unless every count is
  // positive (offsets non-negative) and both windows fit inside the horizon. The message starts
  // with the option's name so that with_block_context places it at the config key.
  void check(int64_t horizon) const;
};

// Index of the candidate [m, Tp, Da] closest to previous [Tp, Da] on the overlap windows.
EFFLOW_EXPORT int64_t select_by_overlap(const Tensor& previous, const Tensor& candidates,
                                        int64_t overlap_from, int64_t overlap);

class EFFLOW_EXPORT CandidateSelectionRuntime {
 public:
  CandidateSelectionRuntime(const Policy& policy, CandidateSelectionOptions options, uint64_t seed);
  // Forgets the previous prediction (new episode); the next call picks at random.
  void reset();
  // observations: one decision's history [1, To, ...]. Returns the actions to execute
  // [execute, Da] in raw units.
  Tensor act(const TensorDict& observations);
  // The NFE of the next decisions (the sampler checks it when it samples).
  void set_nfe(int nfe) { options_.nfe = nfe; }
  const CandidateSelectionOptions& options() const { return options_; }
  const Tensor& last_prediction() const { return previous_; }  // [Tp, Da]
  int64_t last_choice() const { return last_choice_; }

 private:
  const Policy& policy_;
  CandidateSelectionOptions options_;
  Rng rng_;
  int64_t calls_ = 0;
  int64_t last_choice_ = -1;
  Tensor previous_;
};

}  // namespace efflow
