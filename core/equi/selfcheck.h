// The equivariance part of `efflow selfcheck`: small fixed-seed instances of every
// equivariant module, checked over their groups, summarised in one screen.
#pragma once

#include <string>
#include <vector>

#include "efflow_export.h"

namespace efflow::equi {

struct EquivarianceReport {
  std::string name;      // "C8 EquiConditionalUnet1D [16, 32], state"
  std::string elements;  // "all", "quarter turns", "45-degree turns"
  double max_relative_error = 0;
  double bound = 0;  // passed = max_relative_error <= bound
  bool passed = false;
};

// Runs every check (a few seconds on two cores).
EFFLOW_EXPORT std::vector<EquivarianceReport> equivariance_selfcheck();
// One line per report: name, elements, error, bound, PASS/FAIL.
EFFLOW_EXPORT std::string format_equivariance_reports(
    const std::vector<EquivarianceReport>& reports);

}  // namespace efflow::equi
