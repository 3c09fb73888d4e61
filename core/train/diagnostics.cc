#include "efflow/train/diagnostics.h"

#include <cstdio>
#include <nlohmann/json.hpp>

#include "efflow/base/params.h"
#include "efflow/policy/flow_path.h"
#include "efflow/policy/pose.h"
#include "efflow/tensor/autograd.h"
#include "efflow/tensor/ops.h"

namespace efflow {
namespace {

// Bias and variance of `estimates` [windows * draws, ...] (draws of one window adjacent)
// against `target` [windows, ...], per element.
OneStepTimeError bias_and_variance(const std::vector<double>& estimates,
                                   const std::vector<double>& target, int64_t windows,
                                   int64_t draws) {
  const int64_t n = static_cast<int64_t>(target.size()) / windows;  // elements per window
  double bias = 0, variance = 0;
  std::vector<double> average(n);
  for (int64_t w = 0; w < windows; ++w) {
    std::fill(average.begin(), average.end(), 0.0);
    for (int64_t d = 0; d < draws; ++d)
      for (int64_t i = 0; i < n; ++i) average[i] += estimates[(w * draws + d) * n + i];
    for (int64_t i = 0; i < n; ++i) {
      average[i] /= static_cast<double>(draws);
      const double off = average[i] - target[w * n + i];
      bias += off * off;
    }
    for (int64_t d = 0; d < draws; ++d)
      for (int64_t i = 0; i < n; ++i) {
        const double off = estimates[(w * draws + d) * n + i] - average[i];
        variance += off * off;
      }
  }
  OneStepTimeError e;
  e.bias = bias / static_cast<double>(windows * n);
  e.variance = variance / static_cast<double>(windows * draws * n);
  return e;
}

}  // namespace

OneStepProbe::OneStepProbe(const DataSource& held_out, OneStepProbeOptions options)
    : options_(std::move(options)) {
  EFFLOW_CHECK(options_.windows >= 1 && options_.draws >= 2)
      << "OneStepProbe: " << options_.windows << " windows, " << options_.draws << " draws";
  const int64_t rows = held_out.size();
  if (rows == 0) throw UserError(held_out.description() + ": no held-out windows to measure on");
  windows_ = std::min(options_.windows, rows);
  std::vector<int64_t> index(windows_);
  for (int64_t i = 0; i < windows_; ++i) index[i] = i * rows / windows_;
  rows_ = held_out.rows(index);
  for (int64_t w = 0; w < windows_; ++w)
    for (int64_t d = 0; d < options_.draws; ++d) repeat_.push_back(w);
  for (const auto& [key, x] : rows_.observations) repeated_[key] = index_select(x, 0, repeat_);
}

OneStepDiagnostics OneStepProbe::measure(const Policy& policy) const {
  NoGradGuard no_grad;
  Rng rng(options_.seed);
  const int64_t draws = options_.draws, n = windows_ * draws;
  const Normalizer& actions = policy.network().action_normalizer();
  const Tensor x1 = actions.normalize(rows_.actions.to(actions.scale().dtype()));
  const std::vector<double> target = x1.to_vector();
  const Tensor x1_repeated = index_select(x1, 0, repeat_);
  OneStepDiagnostics out;
  // The one-step estimate exists for objectives on the flow path (t = 0 noise, t = 1 data).
  if (policy.objective().supports_clean_action_prediction()) {
    const Tensor condition = policy.condition(repeated_);
    for (double t : options_.times) {
      const Tensor x0 = Tensor::randn(x1_repeated.shape(), rng, x1.dtype());
      const Tensor times = Tensor::full({n}, t, x1.dtype());
      const Tensor x_t = flow_interpolate(x0, x1_repeated, times);
      const Tensor estimate = one_step_estimate(policy.velocity(), x_t, times, condition);
      OneStepTimeError e = bias_and_variance(estimate.to_vector(), target, windows_, draws);
      e.t = t;
      out.per_time.push_back(e);
    }
  }
  const bool has_gripper = x1.size(-1) == kPoseActionDim;
  const std::vector<double> raw = rows_.actions.to_vector();
  for (int nfe : options_.nfe) {
    const Tensor x0 = Tensor::randn(x1_repeated.shape(), rng, x1.dtype());
    const Tensor sample = policy.sample_from_noise(repeated_, x0, nfe, rng);
    const std::vector<double> normalized = actions.normalize(sample).to_vector();
    const OneStepTimeError e = bias_and_variance(normalized, target, windows_, draws);
    OneStepSampleError s;
    s.nfe = nfe;
    s.spread = e.variance;
    s.error = e.bias + e.variance;  // the mean over draws of each draw's squared error
    if (has_gripper) {
      const std::vector<double> predicted = sample.to_vector();
      const int64_t steps = x1.size(1), per_window = steps * kPoseActionDim;
      int64_t wrong = 0;
      for (int64_t r = 0; r < n; ++r) {
        const int64_t w = r / draws;
        for (int64_t k = 0; k < steps; ++k) {
          const double want = raw[w * per_window + k * kPoseActionDim + kPoseActionDim - 1];
          const double got = predicted[r * per_window + k * kPoseActionDim + kPoseActionDim - 1];
          wrong += (want > 0) != (got > 0);
        }
      }
      s.gripper_error = static_cast<double>(wrong) / static_cast<double>(n * steps);
    }
    out.per_nfe.push_back(s);
  }
  return out;
}

ValidationLoss OneStepProbe::validation_loss(const Policy& policy,
                                             const TrainingProgress& progress) const {
  NoGradGuard no_grad;
  // Another stream than measure()'s: the two are separate measurements.
  Rng rng(options_.seed + 1);
  const LossTerms loss =
      policy.loss(repeated_, index_select(rows_.actions, 0, repeat_), rng, progress);
  ValidationLoss out;
  out.total = loss.total.item();
  for (const auto& [name, term] : loss.terms) out.terms.emplace_back(name, term.item());
  return out;
}

std::string validation_loss_json(const ValidationLoss& v) {
  nlohmann::json j = {{"loss", v.total}};
  for (const auto& [name, value] : v.terms) j[name] = value;
  return j.dump();
}

std::string one_step_diagnostics_json(const OneStepDiagnostics& d) {
  nlohmann::json j = nlohmann::json::object();
  if (!d.per_time.empty()) {
    nlohmann::json per_time = nlohmann::json::object();
    for (const OneStepTimeError& e : d.per_time) {
      per_time[format_double(e.t)] = {{"bias", e.bias}, {"variance", e.variance}};
    }
    j["t"] = per_time;
  }
  nlohmann::json per_nfe = nlohmann::json::object();
  for (const OneStepSampleError& s : d.per_nfe) {
    nlohmann::json entry = {{"error", s.error}, {"spread", s.spread}};
    if (s.gripper_error >= 0) entry["gripper_error"] = s.gripper_error;
    per_nfe[std::to_string(s.nfe)] = entry;
  }
  j["nfe"] = per_nfe;
  return j.dump();
}

std::string one_step_diagnostics_summary(const OneStepDiagnostics& d) {
  std::string out;
  char text[64];
  if (!d.per_time.empty()) {
    std::snprintf(text, sizeof text, "1-step mse %.3g",
                  d.per_time.front().bias + d.per_time.front().variance);
    out = text;
  }
  for (const OneStepSampleError& s : d.per_nfe) {
    std::snprintf(text, sizeof text, "%sNFE%d %.3g", out.empty() ? "" : ", ", s.nfe, s.error);
    out += text;
  }
  return out;
}

}  // namespace efflow
