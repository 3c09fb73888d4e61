#include "efflow/tensor/gradcheck.h"

#include <algorithm>
#include <cmath>
#include <sstream>

#include "efflow/tensor/autograd.h"
#include "efflow/tensor/ops.h"

namespace efflow {

GradCheckResult gradcheck(const GradCheckFunction& f, const std::vector<Tensor>& inputs_in,
                          const GradCheckOptions& options) {
  GradCheckResult result;
  // The inputs are used in place (perturbed and restored), so module parameters can be
  // checked through the closure that uses them. Their gradients are replaced.
  std::vector<Tensor> inputs = inputs_in;
  for (Tensor& t : inputs) {
    if (!t.defined()) continue;
    EFFLOW_CHECK(t.dtype() == DType::kFloat64) << "gradcheck: inputs must be float64";
    EFFLOW_CHECK(t.is_leaf()) << "gradcheck: inputs must be leaf tensors";
    t.zero_grad();
  }

  // Analytic gradients of L = sum(f(x) * w).
  Tensor probe;
  {
    NoGradGuard no_grad;
    probe = f(inputs);
  }
  Rng rng(options.seed);
  const Tensor w = Tensor::uniform(probe.shape(), -1.0, 1.0, rng, DType::kFloat64);
  Tensor loss = sum(mul(f(inputs), w));
  loss.backward();

  auto evaluate = [&]() {
    NoGradGuard no_grad;
    return sum(mul(f(inputs), w)).item();
  };

  struct Entry {
    double error;
    size_t input;
    int64_t index;
    double analytic, numeric;
  };
  std::vector<Entry> entries;
  const double h = options.step;
  for (size_t k = 0; k < inputs.size(); ++k) {
    Tensor& x = inputs[k];
    if (!x.defined() || !x.requires_grad()) continue;
    Tensor grad = x.grad();
    double* values = x.data<double>();
    for (int64_t i = 0; i < x.numel(); ++i) {
      const double original = values[i];
      auto at = [&](double offset) {
        values[i] = original + offset;
        return evaluate();
      };
      const double l0 = at(0), lp = at(h), lm = at(-h), lp2 = at(2 * h), lm2 = at(-2 * h);
      values[i] = original;
      const double right = (lp - l0) / h, left = (l0 - lm) / h;
      if (std::abs(right - left) >
          options.kink_threshold * std::max({1.0, std::abs(right), std::abs(left)})) {
        ++result.skipped_kinks;
        continue;
      }
      const double numeric = (-lp2 + 8 * lp - 8 * lm + lm2) / (12 * h);
      const double analytic = grad.defined() ? grad.data<double>()[i] : 0.0;
      const double denom =
          std::max({std::abs(analytic), std::abs(numeric), options.relative_floor});
      const double error = std::abs(analytic - numeric) / denom;
      entries.push_back({error, k, i, analytic, numeric});
      ++result.checked;
      result.max_relative_error = std::max(result.max_relative_error, error);
    }
  }
  std::sort(entries.begin(), entries.end(),
            [](const Entry& a, const Entry& b) { return a.error > b.error; });
  std::ostringstream log;
  log << "checked " << result.checked << " entries, skipped " << result.skipped_kinks
      << " kinks, max relative error " << result.max_relative_error << "\n";
  for (size_t j = 0; j < std::min<size_t>(5, entries.size()); ++j) {
    const Entry& e = entries[j];
    log << "  input " << e.input << " [" << e.index << "]: analytic " << e.analytic << " numeric "
        << e.numeric << " error " << e.error << "\n";
  }
  for (Tensor& t : inputs) {
    if (t.defined()) t.zero_grad();
  }
  result.log = log.str();
  result.ok = result.checked > 0 && result.max_relative_error <= options.tolerance;
  return result;
}

}  // namespace efflow
