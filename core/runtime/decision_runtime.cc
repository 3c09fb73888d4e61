#include "efflow/runtime/decision_runtime.h"

#include <algorithm>

#include "efflow/policy/pose.h"

namespace efflow {
namespace {

// dst = src, reusing dst's memory when both hold the same keys (every step of an episode):
// std::map's assignment would construct each entry anew and allocate its vectors again.
void assign_in_place(ObservationDict& dst, const ObservationDict& src) {
  const bool same_keys = dst.size() == src.size() && std::equal(dst.begin(), dst.end(), src.begin(),
                                                                [](const auto& a, const auto& b) {
                                                                  return a.first == b.first;
                                                                });
  if (!same_keys) {
    dst = src;
    return;
  }
  auto to = dst.begin();
  for (const auto& [key, array] : src) {
    ObservationArray& out = (to++)->second;
    out.shape = array.shape;
    out.f32 = array.f32;  // vector assignment keeps the capacity
    out.u8 = array.u8;
  }
}

}  // namespace

DecisionRuntime::DecisionRuntime(const Policy& policy, DecisionSpec spec)
    : policy_(policy), spec_(std::move(spec)) {
  if (policy_.shapes().action_dim != kPoseActionDim) {
    throw UserError("runtime: the policy predicts " + std::to_string(policy_.shapes().action_dim) +
                    "-D actions; the runtime drives the 10-D pose");
  }
  spec_.selection.check(policy_.shapes().horizon);
  if (spec_.selection.nfe < 1) throw UserError("nfe: expected >= 1");
  ring_.resize(static_cast<size_t>(obs_horizon()));
  ordered_.reserve(ring_.size());
}

void DecisionRuntime::reset(uint64_t seed) {
  selection_.emplace(policy_, spec_.selection, seed);
  seen_ = 0;
  chunk_.clear();  // keeps its capacity
  next_ = pending_ = 0;
}

void DecisionRuntime::set_nfe(int nfe) {
  if (nfe < 1) throw UserError("nfe: expected >= 1, got " + std::to_string(nfe));
  spec_.selection.nfe = nfe;
  if (selection_) selection_->set_nfe(nfe);
}

std::span<const double> DecisionRuntime::act(const ObservationDict& observation) {
  if (!selection_) throw UserError("act before reset: reset the runtime with a seed first");
  // Shapes before anything changes. Values are not checked here: a simulated episode whose
  // physics went non-finite fails as an episode, not as the whole evaluation; the C API
  // refuses non-finite inputs when they are given.
  check_observation(observation, spec_.features, false);
  const int64_t to = obs_horizon();
  assign_in_place(ring_[static_cast<size_t>(seen_ % to)], observation);
  ++seen_;
  if (decides_next()) {
    ordered_.clear();
    for (int64_t i = std::max<int64_t>(0, seen_ - to); i < seen_; ++i) {
      ordered_.push_back(&ring_[static_cast<size_t>(i % to)]);
    }
    observation_history(ordered_, spec_.features, to, history_);
    const Tensor actions = selection_->act(history_);  // [execute, 10] raw
    const float* flat = actions.data<float>();
    pending_ = actions.size(0);
    chunk_.resize(static_cast<size_t>(pending_ * kActionDim));  // allocates on the first call only
    for (int64_t a = 0; a < pending_; ++a) {
      std::array<double, kPoseActionDim> pose;
      std::copy(flat + a * kPoseActionDim, flat + (a + 1) * kPoseActionDim, pose.begin());
      const std::array<double, 7> task_action = task_action_from_pose10(pose);
      std::copy(task_action.begin(), task_action.end(), chunk_.begin() + a * kActionDim);
    }
    next_ = 0;
  }
  return std::span<const double>(chunk_.data() + (next_++) * kActionDim, kActionDim);
}

}  // namespace efflow
