#include "efflow/nn/schedule.h"

#include <algorithm>
#include <cmath>
#include <numbers>

namespace efflow::nn {

double CosineWarmupSchedule::multiplier(int64_t step) const {
  if (step < warmup_steps)
    return static_cast<double>(step) / static_cast<double>(std::max<int64_t>(1, warmup_steps));
  const double progress = static_cast<double>(step - warmup_steps) /
                          static_cast<double>(std::max<int64_t>(1, total_steps - warmup_steps));
  return std::max(0.0, 0.5 * (1.0 + std::cos(std::numbers::pi * num_cycles * 2.0 * progress)));
}

}  // namespace efflow::nn
