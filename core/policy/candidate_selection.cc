#include "efflow/policy/candidate_selection.h"

#include <limits>

#include "efflow/tensor/ops.h"

namespace efflow {

namespace {
void require_at_least(const char* name, int64_t value, int64_t least) {
  if (value < least) {
    throw UserError(std::string(name) + ": expected an int >= " + std::to_string(least) + ", got " +
                    std::to_string(value));
  }
}
void require_window(const char* name, const char* from_name, int64_t from, int64_t count,
                    int64_t horizon) {
  if (from + count > horizon) {
    throw UserError(std::string(name) + ": steps [" + from_name + ", " + from_name + " + " + name +
                    ") = [" + std::to_string(from) + ", " + std::to_string(from + count) +
                    ") must lie inside the prediction horizon of " + std::to_string(horizon) +
                    " steps");
  }
}
}  // namespace

void CandidateSelectionOptions::check(int64_t horizon) const {
  require_at_least("candidates", candidates, 1);
  require_at_least("reset_every", reset_every, 1);
  require_at_least("overlap_from", overlap_from, 0);
  require_at_least("overlap", overlap, 1);
  require_at_least("execute_from", execute_from, 0);
  require_at_least("execute", execute, 1);
  require_at_least("nfe", nfe, 1);
  require_window("overlap", "overlap_from", overlap_from, overlap, horizon);
  require_window("execute", "execute_from", execute_from, execute, horizon);
}

int64_t select_by_overlap(const Tensor& previous, const Tensor& candidates, int64_t overlap_from,
                          int64_t overlap) {
  const int64_t m = candidates.size(0), dim = candidates.size(2), steps = candidates.size(1);
  // In double, as before; tensors from the storage cache rather than vectors (no malloc).
  const Tensor prev_values = previous.to(DType::kFloat64),
               cand_values = candidates.to(DType::kFloat64);
  const double* prev = prev_values.data<double>();
  const double* cand = cand_values.data<double>();
  int64_t best = 0;
  double best_norm = std::numeric_limits<double>::infinity();
  for (int64_t j = 0; j < m; ++j) {
    double sq = 0;
    for (int64_t s = 0; s < overlap; ++s) {
      for (int64_t d = 0; d < dim; ++d) {
        const double diff = prev[(overlap_from + s) * dim + d] - cand[(j * steps + s) * dim + d];
        sq += diff * diff;
      }
    }
    if (sq < best_norm) {
      best_norm = sq;
      best = j;
    }
  }
  return best;
}

CandidateSelectionRuntime::CandidateSelectionRuntime(const Policy& policy,
                                                     CandidateSelectionOptions options,
                                                     uint64_t seed)
    : policy_(policy), options_(options), rng_(seed) {
  options_.check(policy.shapes().horizon);
}

void CandidateSelectionRuntime::reset() {
  calls_ = 0;
  previous_ = Tensor();
  last_choice_ = -1;
}

Tensor CandidateSelectionRuntime::act(const TensorDict& observations) {
  const Tensor candidates =
      policy_.sample(observations, 1, options_.nfe, options_.candidates, rng_);  // [1, m, Tp, Da]
  const Tensor per_candidate = squeeze(candidates, 0);
  const bool random_pick = !previous_.defined() || calls_ % options_.reset_every == 0;
  last_choice_ = random_pick ? rng_.uniform_int(0, options_.candidates)
                             : select_by_overlap(previous_, per_candidate, options_.overlap_from,
                                                 options_.overlap);
  previous_ = squeeze(slice(per_candidate, 0, last_choice_, last_choice_ + 1), 0);
  ++calls_;
  return slice(previous_, 0, options_.execute_from, options_.execute_from + options_.execute);
}

}  // namespace efflow
