// Progress of long work: a one-line bar redrawn in place on a terminal (step, loss, it/s, ETA),
// plain lines every `plain_every` steps otherwise (logs, CI), so that a log never collects
// carriage-return redraws. Used by training and by `efflow collect`.
#pragma once

#include <chrono>
#include <cstdint>
#include <cstdio>
#include <string>

#include "efflow_export.h"

namespace efflow {

// `value` with `digits` significant digits ("0.1235", "3.2e-05", "1234"), for losses of any
// scale: FABO's total is of order 1e-4 (its data term is scaled by 2 dt^2), where a fixed
// number of decimals shows only zeros.
EFFLOW_EXPORT std::string significant_digits(double value, int digits = 4);

class EFFLOW_EXPORT ProgressBar {
 public:
  // `first`: work already done before this bar started (a resumed run); rates count from it.
  ProgressBar(std::string label, int64_t total, int64_t plain_every, std::FILE* out = stderr,
              int64_t first = 0);
  // `status` is shown after the counts, e.g. "loss 0.1234". May be called again with the same
  // `done` (e.g. a failed attempt that kept nothing); off a terminal that prints no new line.
  void update(int64_t done, const std::string& status);
  void finish(const std::string& status);
  double elapsed_s() const;
  double rate_per_s(int64_t done) const;

 private:
  std::string label_;
  int64_t total_, plain_every_, first_;
  std::FILE* out_;
  bool tty_;
  int64_t last_plain_done_ = -1;
  std::chrono::steady_clock::time_point start_;
  std::chrono::steady_clock::time_point last_draw_;
};

}  // namespace efflow
