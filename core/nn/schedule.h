// Learning-rate schedules as multipliers of the base rate, evaluated at the number of
// optimiser steps taken so far (PyTorch LambdaLR semantics: step 0 is the first update).
#pragma once

#include <cstdint>

#include "efflow_export.h"

namespace efflow::nn {

// diffusers' get_cosine_schedule_with_warmup: linear warm-up from 0 over `warmup_steps`, then
// a cosine from 1 to 0 over the remaining steps (num_cycles = 0.5 is a half cosine).
struct EFFLOW_EXPORT CosineWarmupSchedule {
  int64_t warmup_steps = 500;
  int64_t total_steps = 10000;
  double num_cycles = 0.5;
  double multiplier(int64_t step) const;
};

}  // namespace efflow::nn
