// Gradient checking: compares reverse-mode gradients with central differences in float64.
//
// The checked scalar is L(x) = sum(f(x) * w) with a fixed random projection w, so every
// entry of the Jacobian contributes. Numerical derivatives use the 4-point stencil
//   (-L(x+2h) + 8 L(x+h) - 8 L(x-h) + L(x-2h)) / 12h.
// A point where the one-sided slopes disagree is a kink (relu at 0, abs, clamp bounds, max
// ties): it is skipped and counted, never silently passed. Modelled on ggml's
// test-backend-ops and Ceres' GradientChecker (both Jacobians plus an error log).
#pragma once

#include <functional>
#include <string>
#include <vector>

#include "efflow/tensor/tensor.h"

namespace efflow {

struct GradCheckOptions {
  double step = 1e-4;            // h
  double tolerance = 1e-6;       // max accepted relative error
  double relative_floor = 1e-3;  // denominators are at least this (gradients near 0)
  double kink_threshold = 1e-2;  // one-sided slopes differing by more than this => kink
  uint64_t seed = 1234;          // for the projection w
};

struct GradCheckResult {
  bool ok = false;
  double max_relative_error = 0;
  int64_t checked = 0;
  int64_t skipped_kinks = 0;
  std::string log;  // worst entries: input, index, analytic, numeric
};

using GradCheckFunction = std::function<Tensor(const std::vector<Tensor>&)>;

// Inputs must be float64 leaves; the ones with requires_grad() set are checked. They are
// perturbed in place and restored, so `f` may also reach them indirectly (module parameters).
// Their gradients are cleared before and after.
EFFLOW_EXPORT GradCheckResult gradcheck(const GradCheckFunction& f,
                                        const std::vector<Tensor>& inputs,
                                        const GradCheckOptions& options = {});

}  // namespace efflow
